"""The size guard: a size that would make too many quads is refused before any heavy work, with
the estimate in the message; a size larger than the part is clamped to its diagonal."""

import json
from pathlib import Path

import cadquery as cq
import numpy as np
import pytest

import occ_bridge as ob
from dmsh_cad import cli, mesh_polygon
from dmsh_cad.errors import OptionError
from dmsh_cad.limits import MAX_QUADS
from dmsh_cad.sizing import default_size
from dmsh_cad.surface import estimate_quads, mesh_shape, mesh_step, size_field_counts

ROOT = Path(__file__).resolve().parents[2]
BRACKET = ROOT / "samples" / "step" / "bracket.step"
SQUARE = [(0, 0), (1, 0), (1, 1), (0, 1)]


def test_the_estimate_is_close_to_the_quads_made():
    wp = cq.Workplane().box(10, 8, 5)
    m = ob.extract_model(ob.load_shape(wp.val()))
    n, _ = size_field_counts(m, 1.0)
    mesh = mesh_shape(wp, size=1.0, workers=1)
    assert estimate_quads(m, n) == pytest.approx(len(mesh.quads), rel=0.1)
    bm = ob.extract_model(ob.load_step(BRACKET))
    n, _ = size_field_counts(bm, default_size(bm))
    assert 0.5 * 1942 < estimate_quads(bm, n) < 2 * 1942  # the bracket's default mesh: 1942 quads


@pytest.mark.occ
def test_a_tiny_size_on_a_part_is_refused_with_the_estimate():
    with pytest.raises(OptionError, match=r"about [\d,]+ quads at this size, more than max_quads=5,000,000"):
        mesh_step(BRACKET, size=1e-4)
    with pytest.raises(OptionError, match="max_quads=1,000"):
        mesh_shape(cq.Workplane().box(10, 10, 10), size=0.1, max_quads=1000)


def test_a_tiny_size_in_2d_is_refused_before_resampling():
    for size in (1e-4, 1e-12):  # 1e-12 would be 4e12 boundary nodes if resampled
        with pytest.raises(OptionError, match="quads at this size"):
            mesh_polygon(SQUARE, size=size)
    # given boundary nodes: the estimate from their spacing
    t = np.linspace(0, 1, 2001)[:-1]
    dense = np.concatenate([np.c_[t, 0 * t], np.c_[1 + 0 * t, t], np.c_[1 - t, 1 + 0 * t], np.c_[0 * t, 1 - t]])
    with pytest.raises(OptionError):
        mesh_polygon(dense, max_quads=1000)


def test_max_quads_none_lifts_the_limit_and_bad_values_are_refused():
    assert len(mesh_polygon(SQUARE, size=0.01, max_quads=None).quads) > 9000
    for bad in (0, -5, 2.5, "many", True):
        with pytest.raises(OptionError, match="max_quads"):
            mesh_polygon(SQUARE, size=0.1, max_quads=bad)
        with pytest.raises(OptionError, match="max_quads"):
            mesh_step(BRACKET, max_quads=bad)
    assert MAX_QUADS >= 1_000_000


def test_cli_max_quads(tmp_path, capsys):
    dom = tmp_path / "square.json"
    dom.write_text(json.dumps({"outer": SQUARE}))
    out = tmp_path / "m.vtu"
    assert cli.main(["mesh", str(dom), "--size", "0.01", "--max-quads", "100", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "max_quads=100" in err[0]
    assert not out.exists() and list(tmp_path.iterdir()) == [dom]
    assert cli.main(["mesh", str(dom), "--size", "0.01", "--max-quads", "0", "-o", str(out)]) == 0
    assert out.exists()
    assert cli.main(["mesh", str(dom), "--max-quads", "-1"]) == 2


@pytest.mark.occ
def test_a_size_larger_than_the_part_is_clamped_to_its_diagonal(capsys):
    bm = ob.extract_model(ob.load_step(BRACKET))
    mesh = mesh_step(BRACKET, size=10 * bm.diagonal, workers=1)  # failed before: folded cylinder
    mesh.validate(closed=True)
    assert mesh.info["size_clamped"] == {"asked": pytest.approx(10 * bm.diagonal), "used": pytest.approx(bm.diagonal)}
    assert mesh.info["size"] == pytest.approx(bm.diagonal)
    assert cli.main(["mesh", str(BRACKET), "--size", str(10 * bm.diagonal)]) == 0
    assert "larger than the part" in capsys.readouterr().out
