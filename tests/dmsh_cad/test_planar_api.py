"""mesh_polygon, QuadMesh, io and the CLI: the public 2D surface."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dmsh_cad
from dmsh_cad import GeometryError, MeshingError, OptionError, QuadMesh
from tests.shapes import circle, l_shape, square

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples" / "domains"
SHARED = ROOT.parent / "shared" / "domains"


def test_odd_total_is_a_geometry_error():
    with pytest.raises(GeometryError, match="odd"):
        dmsh_cad.mesh_polygon(circle(7))
    with pytest.raises(GeometryError, match="odd"):
        dmsh_cad.mesh_polygon(circle(20), [circle(5, 0.3)])


def test_bad_loops_are_geometry_errors():
    with pytest.raises(GeometryError, match="self-intersects"):
        dmsh_cad.mesh_polygon([[0, 0], [1, 1], [1, 0], [0, 1]])
    with pytest.raises(GeometryError, match="zero-length"):
        dmsh_cad.mesh_polygon([[0, 0], [1, 0], [1, 0], [1, 1], [0.5, 1.5], [0, 1]])
    with pytest.raises(GeometryError, match="at least 3"):
        dmsh_cad.mesh_polygon([[0, 0], [1, 0]])
    with pytest.raises(GeometryError):
        dmsh_cad.mesh_polygon([[0, 0], [1, 0], [np.nan, 1], [0, 1]])
    with pytest.raises(GeometryError, match="inside"):
        dmsh_cad.mesh_polygon(circle(20), [circle(8, 0.5, (2, 0))])
    with pytest.raises(GeometryError, match="overlaps"):
        dmsh_cad.mesh_polygon(circle(20, 2), [circle(8, 0.5), circle(8, 0.5, (0.3, 0))])
    with pytest.raises(GeometryError):
        dmsh_cad.mesh_polygon("not a polygon")


def test_options_are_checked():
    with pytest.raises(OptionError):
        dmsh_cad.mesh_polygon(square(2), method="magic")
    with pytest.raises(OptionError):
        dmsh_cad.mesh_polygon(square(2), size=-1.0)
    # the agent meshes simply connected regions only; asked alone for a hole, it says so
    with pytest.raises(MeshingError, match="simply connected"):
        dmsh_cad.mesh_polygon(circle(24, 2), [circle(8, 0.5)], method="agent")


def test_the_shipped_agent_meshes_a_square_alone_and_auto_reports_it():
    from dmsh_cad.planar import AUTO_AGENT_MAX_NODES

    m = dmsh_cad.mesh_polygon(square(6), method="agent")
    assert m.info["blocks"][0]["method"] == "agent"
    assert m.quality()["min"] > 0.5 and len(m.quads) >= 36
    m.validate()
    from dmsh_cad.io import read_domain

    star = read_domain(ROOT / "samples" / "domains" / "star1.json")[0]
    a = dmsh_cad.mesh_polygon(star)  # not a submappable block: the agent's, against the fallback
    info = a.info["blocks"][0]
    alone = dmsh_cad.mesh_polygon(star, method="agent").quality()
    if info["method"] == "fallback" and len(star) > AUTO_AGENT_MAX_NODES:  # 160 nodes: not the agent's in auto
        assert f"agent: {len(star)} boundary nodes, above {AUTO_AGENT_MAX_NODES} for auto" in info["tried"]
    elif info["method"] == "fallback":  # kept only where it beats the agent's mesh
        assert any(t.startswith("agent: min") for t in info["tried"])
        assert a.quality()["mean"] >= alone["mean"] and a.quality()["min"] >= alone["min"]
    else:
        assert info["method"] == "agent"


def test_closing_point_and_orientation_are_accepted():
    sq = square(3)
    a = dmsh_cad.mesh_polygon(np.r_[sq, sq[:1]])
    b = dmsh_cad.mesh_polygon(sq[::-1])
    assert len(a.points) >= len(sq) and b.quality()["min"] > 0
    np.testing.assert_array_equal(b.points[: len(sq), :2], sq[::-1])


def test_size_resamples_keeps_corners_and_fixes_parity():
    outer = np.array([[0, 0], [3, 0], [3, 1], [0, 1.0]])  # 4 corners, perimeter 8
    m = dmsh_cad.mesh_polygon(outer, size=0.3)
    b = m.points[m.boundary_edges.ravel(), :2]
    for c in outer:
        assert np.min(np.linalg.norm(b - c, axis=1)) < 1e-12
    le = np.linalg.norm(np.diff(m.points[m.boundary_edges][:, :, :2], axis=1)[:, 0], axis=1)
    assert 0.2 < le.mean() < 0.4
    # an odd count after resampling gets one more node
    tri = np.array([[0, 0], [1, 0], [0.5, 0.9]])
    m = dmsh_cad.mesh_polygon(tri, size=0.31)
    assert len(m.boundary_edges) % 2 == 0
    assert m.quality()["min"] > 0.2


def test_info_blocks_report_the_method():
    m = dmsh_cad.mesh_polygon(l_shape(4))
    (block,) = m.info["blocks"]
    # an L whose sides match is a submapped grid: no irregular node inside
    assert block["method"] == "submap" and block["steps"] == len(m.quads)
    assert m.quality()["irregular"] == 0.0
    assert block["min_quality"] == pytest.approx(m.quality()["min"])
    m2 = dmsh_cad.mesh_polygon(l_shape(4))
    np.testing.assert_array_equal(m.quads, m2.quads)  # deterministic
    np.testing.assert_array_equal(m.points, m2.points)
    sq = dmsh_cad.mesh_polygon(square(4))
    assert sq.info["blocks"][0]["method"] == "mapped" and sq.quality()["min"] == pytest.approx(1.0)


def test_quadmesh_is_frozen_and_checks_itself():
    m = dmsh_cad.mesh_polygon(square(3))
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        m.points = None
    with pytest.raises(ValueError):
        m.points[0, 0] = 5.0
    assert m.points.shape[1] == 3 and m.points.dtype == np.float64 and m.quads.dtype == np.int64
    q = m.quality()
    assert set(q) >= {"min", "mean", "var", "below_0.3", "quads"}
    flipped = QuadMesh(m.points, m.quads[:, ::-1])
    with pytest.raises(MeshingError, match="inverted"):
        flipped.validate()
    shared3 = QuadMesh(m.points, np.r_[m.quads, m.quads[:1]])
    with pytest.raises(MeshingError):
        shared3.validate()
    with pytest.raises(MeshingError, match="open edges"):
        m.validate(closed=True)
    assert m.scaled(2.0).quality()["min"] == pytest.approx(q["min"])


@pytest.mark.parametrize("suffix", [".vtu", ".vtk", ".msh", ".inp", ".obj", ".xdmf"])
def test_write_read_round_trip(tmp_path, suffix):
    m = dmsh_cad.mesh_polygon(l_shape(3))
    path = tmp_path / f"m{suffix}"
    m.write(path)
    back = dmsh_cad.read(path)
    np.testing.assert_allclose(back.points, m.points, atol=1e-9)
    np.testing.assert_array_equal(back.quads, m.quads)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary left behind


def test_failed_write_leaves_nothing(tmp_path):
    m = dmsh_cad.mesh_polygon(square(2))
    with pytest.raises(GeometryError):
        m.write(tmp_path / "m.unknown")
    with pytest.raises(TypeError):
        m.write(tmp_path / "m.vtu", no_such_option=1)
    assert list(tmp_path.iterdir()) == []


def _domains():
    folders = [SAMPLES] + ([SHARED] if SHARED.is_dir() else [])
    out = {}
    for folder in folders:
        for f in sorted(folder.glob("**/*.json")):
            outer, holes = dmsh_cad.read_domain(f)
            if len(outer) >= 24 and len(outer) % 2 == 0 and not dmsh_cad.planar.loop_defects(outer):
                out[f.stem] = outer
    return out


# star2: 30 nodes on a star with 26-degree tips, 3 nodes per edge: its tip quads cap the
# fallback's mean near 0.84 (min 0.44 is the tips' own sine, the best possible); "auto" keeps
# the agent's mesh only where it is better, which depends on the shipped weights: not strict
KNOWN_BELOW_BAR = {"star2"}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=False, reason="mean capped by sharp tips"))
        if n in KNOWN_BELOW_BAR
        else n
        for n in sorted(_domains())
    ],
)
def test_real_domains_meet_the_quality_bar(name):
    outer = _domains()[name]
    m = dmsh_cad.mesh_polygon(outer)
    m.validate()
    q = m.quality()
    assert q["min"] >= 0.2 and q["mean"] >= 0.85, q


def test_cli_mesh_and_errors(tmp_path):
    out = tmp_path / "star.vtu"
    rep = tmp_path / "r.json"
    run = lambda *a: subprocess.run([sys.executable, "-m", "dmsh_cad", *a], capture_output=True, text=True, cwd=ROOT)  # noqa: E731
    r = run("mesh", str(SAMPLES / "star1.json"), "-o", str(out), "--report", str(rep))
    assert r.returncode == 0, r.stderr
    assert "quads" in r.stdout and out.exists()
    assert json.loads(rep.read_text())["quality"]["min"] > 0.2
    r = run("mesh", str(tmp_path / "missing.json"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps([[0, 0], [1, 0], [1, 1]]))
    r = run("mesh", str(odd), "-o", str(tmp_path / "odd.vtu"))
    assert r.returncode == 2 and "odd" in r.stderr
    assert not (tmp_path / "odd.vtu").exists()
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    assert run("mesh", str(bad)).returncode == 2


def test_written_files_get_the_usual_mode(tmp_path):
    import os

    m = dmsh_cad.mesh_polygon(square(2))
    m.write(tmp_path / "m.vtu")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "m.vtu").stat().st_mode & 0o777 == 0o666 & ~mask


def test_agent_batch_equals_one_block_at_a_time():
    from dmsh_cad.planar import mesh_regions_agent, prepare_region

    regions = [prepare_region(l_shape(4)), prepare_region(circle(24)), prepare_region(square(5))]
    batch = mesh_regions_agent(regions)
    for region, got in zip(regions, batch):
        (alone,) = mesh_regions_agent([region])
        assert not isinstance(got, Exception) and not isinstance(alone, Exception)
        np.testing.assert_array_equal(got[1], alone[1])
        np.testing.assert_allclose(got[0], alone[0], atol=1e-12)
