"""Real STEP parts written by others (tests/data/README.md): an assembly of three bodies and a
shell with a B-spline face, meshed watertight, all quads, nothing below 0.2."""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cadquery")
from dmsh_cad.surface import mesh_step  # noqa: E402

pytestmark = pytest.mark.occ
DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.mark.parametrize("name", ["mechanism_assembly_support_bearing_shaft.stp", "wavy_cube_bspline_top.step"])
def test_real_part(name):
    mesh = mesh_step(DATA / name, workers=1)
    mesh.validate(closed=True)
    assert mesh.quads.shape[1] == 4
    assert mesh.quality()["min"] > 0.2
    assert set(np.unique(mesh.face_ids)) == set(range(mesh.info["faces"]))
