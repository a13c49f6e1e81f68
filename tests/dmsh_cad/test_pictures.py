"""Pictures where people look rather than read: the scaled Jacobian's histogram, the worst
quads framed, a mesh's own PNG (what a notebook shows), the conversions to PyVista and meshio."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import dmsh_cad
from dmsh_cad import viz
from dmsh_cad.errors import OptionError
from tests.shapes import circle, square


@pytest.fixture(scope="module")
def holed():
    return dmsh_cad.mesh_polygon(square(12, 3.0), [circle(16, 0.6, (1.5, 1.5))[::-1]], method="fallback")


def test_histogram_is_a_png_of_the_quality(holed, tmp_path):
    target = tmp_path / "sub" / "h.png"
    viz.histogram(holed, target)
    img = np.asarray(Image.open(target).convert("RGB"))
    assert img.shape[0] > 200 and img.shape[1] > 300
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 10  # bars, axes, text: not a blank page
    assert [p.name for p in target.parent.iterdir()] == ["h.png"]  # no temporary file left


def test_histogram_refuses_another_format_and_writes_nothing(holed, tmp_path):
    with pytest.raises(OptionError, match="png"):
        viz.histogram(holed, tmp_path / "h.jpg")
    assert list(tmp_path.iterdir()) == []


def test_worst_quads_are_the_lowest_scaled_jacobians(holed):
    sj = holed.scaled_jacobian()
    bad = viz.worst_quads(holed, 5)
    assert len(bad) == 5 and np.all(np.diff(sj[bad]) >= 0)
    assert sj[bad].max() <= np.sort(sj)[4]
    assert len(viz.worst_quads(holed, 10**6)) == len(sj)
    with pytest.raises(OptionError):
        viz.worst_quads(holed, 0)


def test_worst_bounds_hold_the_worst_quads(holed):
    bad = viz.worst_quads(holed, 3)
    b = np.array(viz.worst_bounds(holed, bad)).reshape(3, 2)
    pts = holed.points[holed.quads[bad]].reshape(-1, 3)
    assert np.all(pts >= b[:, 0]) and np.all(pts <= b[:, 1])


def test_screenshot_with_worst_draws_them_in_red(holed, tmp_path):
    plain, marked = tmp_path / "plain.png", tmp_path / "worst.png"
    viz.show(holed, screenshot=plain)
    viz.show(holed, screenshot=marked, worst=4)
    def red(p):  # lit red: (200, 0, 0) here
        img = np.asarray(Image.open(p).convert("RGB")).astype(int)
        return int(np.sum((img[..., 0] > 150) & (img[..., 1] < 60) & (img[..., 2] < 60)))

    assert red(plain) == 0 and red(marked) > 50


def test_a_mesh_shows_itself_as_png(holed):
    png = holed._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    img = Image.open(__import__("io").BytesIO(png))
    assert img.size == (800, 600)


def test_to_pyvista_and_to_meshio(holed):
    poly = holed.to_pyvista()
    assert poly.n_cells == len(holed.quads) and poly.n_points == len(holed.points)
    np.testing.assert_allclose(poly.cell_data["scaled_jacobian"], holed.scaled_jacobian())
    m = holed.to_meshio()
    assert m.cells[0].type == "quad"
    np.testing.assert_array_equal(m.cells[0].data, holed.quads)
    np.testing.assert_allclose(m.points, holed.points)


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "dmsh_cad", *args], cwd=cwd, capture_output=True, text=True, timeout=600)


def test_mesh_report_writes_the_histogram_beside_the_json(tmp_path):
    dom = tmp_path / "plate.json"
    pts = square(10, 2.0)
    dom.write_text(json.dumps({"outer": pts.tolist(), "holes": [circle(12, 0.4, (1, 1))[::-1].tolist()]}))
    r = _cli("mesh", str(dom), "--report", str(tmp_path / "r.json"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "r.json").is_file() and (tmp_path / "r.png").is_file()
    Image.open(tmp_path / "r.png").verify()


def test_view_histogram_and_worst(tmp_path):
    dom = tmp_path / "plate.json"
    dom.write_text(json.dumps({"outer": square(10, 2.0).tolist(), "holes": [circle(12, 0.4, (1, 1))[::-1].tolist()]}))
    r = _cli("view", str(dom), "--screenshot", "v.png", "--worst", "3", "--histogram", "h.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert Path(tmp_path / "v.png").is_file() and Path(tmp_path / "h.png").is_file()
    bad = _cli("view", str(dom), "--screenshot", "w.png", "--worst", "0", cwd=tmp_path)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "w.png").exists()
