"""``view`` opens a real window where there is a display, and says so where there is none
(issue 11, item 7).

The window test runs ``python -m dmsh_cad view`` under Xvfb (Debian's ``xvfb``; ``.ci/run``
installs it where it is missing), finds the PyVista window with ``xwininfo`` while ``view``
still runs, and reads the picture in it from Xvfb's frame buffer (``-fbdir``: the screen as an
XWD file), which must hold more than one colour. It skips where Xvfb or xwininfo is missing.
"""

from __future__ import annotations

import os
import re
import select
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dmsh_cad
from dmsh_cad.errors import DisplayMissing, OptionError
from dmsh_cad.viz import _x_server_answers

ROOT = Path(__file__).resolve().parents[2]
TITLE = "dmsh_cad view m.vtu"  # the window title view gives a file m.vtu


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory) -> Path:
    """A small quad mesh (an L-shape, a few hundred quads) written as ``.vtu``."""
    m = dmsh_cad.mesh_polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], size=0.1)
    path = tmp_path_factory.mktemp("view") / "m.vtu"
    m.write(path)
    return path


def env_without(*names: str, **extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in names}
    env.update(extra)
    return env


def start_xvfb(fbdir: Path) -> tuple[subprocess.Popen, str]:
    """Xvfb on a display it picks free itself (``-displayfd``), its screen kept in ``fbdir``."""
    r, w = os.pipe()
    xvfb = subprocess.Popen(
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-fbdir", str(fbdir), "-nolisten", "tcp"],
        pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    os.close(w)
    number = b""
    deadline = time.monotonic() + 20
    while not number.endswith(b"\n") and time.monotonic() < deadline:
        if select.select([r], [], [], 0.2)[0]:
            chunk = os.read(r, 16)
            if not chunk:
                break
            number += chunk
    os.close(r)
    if not number.strip():
        xvfb.kill()
        pytest.fail("Xvfb did not start")
    return xvfb, f":{number.decode().strip()}"


def read_xwd(path: Path) -> np.ndarray:
    """An XWD file of a TrueColor screen (as Xvfb keeps it) as an ``(h, w)`` uint32 array of
    pixel values, colour bits only."""
    data = path.read_bytes()
    h = struct.unpack(">25I", data[:100])
    assert h[1] == 7, "not an XWD file"
    size, bpp, per_line, ncolors = h[0], h[11], h[12], h[19]
    width, height, little = h[4], h[5], h[7] == 0
    assert bpp == 32, f"{bpp} bits per pixel"
    start = size + 12 * ncolors
    rows = np.frombuffer(data, dtype="<u4" if little else ">u4", count=per_line * height // 4, offset=start)
    pixels = rows.reshape(height, per_line // 4)[:, :width]
    return pixels & np.uint32(h[14] | h[15] | h[16])


def find_window(display: str, title: str) -> tuple[int, int, int, int] | None:
    """``(x, y, width, height)`` of the viewable window called ``title``, or None."""
    env = env_without(DISPLAY=display)
    tree = subprocess.run(["xwininfo", "-root", "-tree"], capture_output=True, text=True, env=env).stdout
    for wid in re.findall(rf'^\s*(0x[0-9a-f]+) "{re.escape(title)}"', tree, re.M):
        info = subprocess.run(["xwininfo", "-id", wid], capture_output=True, text=True, env=env).stdout
        if "IsViewable" not in info:
            continue
        keys = ("Absolute upper-left X", "Absolute upper-left Y", "Width", "Height")
        x, y, w, h = (int(re.search(rf"{k}:\s*(-?\d+)", info).group(1)) for k in keys)
        return x, y, w, h
    return None


@pytest.mark.skipif(not (shutil.which("Xvfb") and shutil.which("xwininfo")), reason="needs Xvfb and xwininfo (apt-get install xvfb x11-utils)")
def test_view_opens_a_window_and_draws_the_mesh_under_xvfb(mesh_file, tmp_path):
    xvfb, display = start_xvfb(tmp_path)
    view = None
    try:
        env = env_without("VTK_DEFAULT_OPENGL_WINDOW", "PYVISTA_OFF_SCREEN", "WAYLAND_DISPLAY", DISPLAY=display)
        view = subprocess.Popen(
            [sys.executable, "-m", "dmsh_cad", "view", str(mesh_file)],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        colours, where = 0, None
        deadline = time.monotonic() + 45
        while time.monotonic() < deadline and view.poll() is None:
            where = find_window(display, TITLE)
            if where:
                x, y, w, h = where
                colours = len(np.unique(read_xwd(tmp_path / "Xvfb_screen0")[y : y + h, x : x + w]))
                if colours > 1:
                    break
            time.sleep(0.5)
        if view.poll() is not None:
            out, err = view.communicate()
            pytest.fail(f"view returned (code {view.returncode}) instead of showing a window: {err[-2000:]}")
        assert where is not None, "no window of view's on the display"
        assert _x_server_answers(display)
        assert where[2:] == (1200, 900), where
        assert colours > 1, "the window is blank"
        time.sleep(1.0)
        assert view.poll() is None, "view did not block on its window"
    finally:
        for p in (view, xvfb):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


def test_view_without_a_display_says_use_screenshot(mesh_file):
    env = env_without("DISPLAY", "WAYLAND_DISPLAY", "VTK_DEFAULT_OPENGL_WINDOW")
    t = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "dmsh_cad", "view", str(mesh_file)], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "no display" in lines[0] and "--screenshot" in lines[0]
    assert time.monotonic() - t < 60


def unused_display() -> str:
    n = next(n for n in range(271, 400) if not _x_server_answers(f":{n}", timeout=0.5))
    return f":{n}"


@pytest.mark.skipif(sys.platform in ("win32", "darwin"), reason="always a display there")
def test_view_with_a_display_nobody_answers_on(mesh_file):
    display = unused_display()
    env = env_without("VTK_DEFAULT_OPENGL_WINDOW", DISPLAY=display)
    r = subprocess.run([sys.executable, "-m", "dmsh_cad", "view", str(mesh_file)], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert f"no X server answers on DISPLAY={display}" in lines[0] and "--screenshot" in lines[0]


def test_x_server_over_tcp_is_seen():
    import socket

    for n in range(63, 120):
        server = socket.socket()
        try:
            server.bind(("127.0.0.1", 6000 + n))
        except OSError:
            server.close()
            continue
        server.listen(1)
        try:
            assert _x_server_answers(f"127.0.0.1:{n}.0")
        finally:
            server.close()
        assert not _x_server_answers(f"127.0.0.1:{n}.0")
        assert not _x_server_answers(f"unix:{n}")
        return
    pytest.skip("no free port for a pretend X server")


@pytest.mark.skipif(sys.platform in ("win32", "darwin"), reason="always a display there")
def test_show_needs_a_display_for_a_window_and_none_off_screen(mesh_file, tmp_path, monkeypatch):
    from dmsh_cad.viz import show

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("VTK_DEFAULT_OPENGL_WINDOW", raising=False)
    mesh = dmsh_cad.read(mesh_file)
    with pytest.raises(DisplayMissing, match="screenshot="):
        show(mesh)
    with pytest.raises(OptionError, match="screenshot"):
        show(mesh, screenshot=tmp_path / "x.gif")
    png = tmp_path / "shots" / "x.png"
    show(mesh, screenshot=png, color="face")
    from PIL import Image

    image = np.asarray(Image.open(png))
    assert image.shape[:2] == (900, 1200) and len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 1
    assert sorted(p.name for p in png.parent.iterdir()) == ["x.png"]  # no temporary file left
    assert "VTK_DEFAULT_OPENGL_WINDOW" not in os.environ  # EGL was for that plotter only


def test_render_window_class_is_egl_off_screen_only(monkeypatch):
    from dmsh_cad.viz import _render_window_class

    key = "VTK_DEFAULT_OPENGL_WINDOW"
    monkeypatch.setenv(key, "vtkEGLRenderWindow")  # left over, or set for headless rendering
    with _render_window_class(off_screen=False):
        assert key not in os.environ  # a window must not be an off-screen one
    assert os.environ[key] == "vtkEGLRenderWindow"
    monkeypatch.delenv(key)
    with _render_window_class(off_screen=True):
        assert os.environ.get(key) == ("vtkEGLRenderWindow" if sys.platform.startswith("linux") else None)
    assert key not in os.environ
    monkeypatch.setenv(key, "vtkXOpenGLRenderWindow")  # the user's choice is kept
    with _render_window_class(off_screen=False):
        assert os.environ[key] == "vtkXOpenGLRenderWindow"
