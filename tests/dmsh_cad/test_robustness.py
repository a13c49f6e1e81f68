"""Shapes of the kinds real parts contain (benchmarks/robustness.py makes them) through the
whole surface pipeline: every mesh valid, all quads, watertight where the solid is closed, and
its minimum scaled Jacobian above 0.2 (none of these shapes has a corner sharp enough to forbid
it). A quick handful runs by default, the whole sweep with ``-m slow``."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cadquery")
from dmsh_cad.surface import mesh_shape  # noqa: E402

pytestmark = pytest.mark.occ
_spec = importlib.util.spec_from_file_location(
    "robustness", Path(__file__).resolve().parents[2] / "benchmarks" / "robustness.py"
)
robustness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(robustness)
SHAPES = robustness.shapes()
OPEN = {"open_face", "bspline_patch"}
QUICK = ["sphere", "sphere_drilled", "sphere_bore_off_seam", "sphere_hole_near_pole", "cone_narrow", "closed_revolve_long", "cone_apex", "drill_point_hole", "vase_revolve", "pipe_tee", "capsule"]


def check(name):
    mesh = mesh_shape(SHAPES[name](), workers=1)
    mesh.validate(closed=name not in OPEN)
    assert mesh.quads.shape[1] == 4
    assert mesh.quality()["min"] > 0.2, [
        (b["face"], b["frame"], b["method"], round(b["min_quality_3d"], 3)) for b in mesh.info["blocks"]
    ]
    assert mesh.info["quality_bound"] >= 0.2
    return mesh


@pytest.mark.parametrize("name", QUICK)
def test_quick_shapes(name):
    check(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(SHAPES) - set(QUICK)))
def test_every_shape(name):
    check(name)


def test_a_drilled_sphere_is_cut_into_caps_and_a_band():
    """Both poles get a fan cap, the rest is a conformal band."""
    mesh = check("sphere_drilled")
    frames = sorted(b["frame"] for b in mesh.info["blocks"] if b["face"] == 0)
    assert frames == ["band", "fan", "fan"]
    fans = [b for b in mesh.info["blocks"] if b["frame"] == "fan"]
    assert all(b["steps"] == 4 for b in fans)  # four quads of about 90 degrees at each pole
    # the cut circles' nodes lie on the sphere
    np.testing.assert_allclose(np.linalg.norm(mesh.points[np.unique(mesh.quads[mesh.face_ids == 0])], axis=1), 10, atol=1e-6)
