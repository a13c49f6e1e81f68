"""PyVista view of a quad mesh, coloured by scaled Jacobian or by CAD face.

A window opens on the platform's own OpenGL window (X on Linux), where there is a display (on
X11: ``DISPLAY`` set and a server answering there; else :class:`DisplayMissing`).
Off-screen rendering (screenshots) uses EGL on Linux, which needs no display at all.
"""

from __future__ import annotations

import os
import re
import socket
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import DependencyMissing, DisplayMissing, OptionError
from .mesh import QuadMesh

__all__ = ["to_pyvista", "show", "histogram", "worst_quads", "png_bytes", "window_unavailable", "SCREENSHOT_SUFFIXES"]

#: screenshot suffix -> Pillow format
SCREENSHOT_SUFFIXES = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".bmp": "BMP", ".tif": "TIFF", ".tiff": "TIFF"}

#: VTK reads this when a render window is made, to pick its class
_VTK_WINDOW = "VTK_DEFAULT_OPENGL_WINDOW"
#: render windows that cannot show anything on a screen
_OFF_SCREEN_WINDOWS = ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")


def _pv():
    try:
        import pyvista as pv
    except ImportError as exc:  # pragma: no cover - pyvista is a runtime dependency
        raise DependencyMissing("viewing needs pyvista: pip install pyvista") from exc
    return pv


def window_unavailable() -> str | None:
    """Why no window can be opened here, or None where one can: always on Windows and macOS;
    elsewhere (X11) where ``DISPLAY`` is set and an X server answers on it."""
    if sys.platform in ("win32", "darwin"):
        return None
    display = os.environ.get("DISPLAY", "")
    if not display:
        return "no display to open a window on (DISPLAY is not set)"
    if not _x_server_answers(display):
        return f"no display to open a window on (no X server answers on DISPLAY={display})"
    return None


def _x_server_answers(display: str, timeout: float = 2.0) -> bool:
    """Whether something accepts a connection where X clients would connect for ``display``
    (``[host]:number[.screen]``: a local socket, or TCP port 6000 + number); True for a form
    not understood here, so that VTK is left to try."""
    m = re.fullmatch(r"(?P<host>[^:]*):(?P<num>\d+)(\.\d+)?", display)
    if m is None:
        return True
    host, num = m["host"], int(m["num"])
    if host in ("", "unix"):
        path = f"/tmp/.X11-unix/X{num}"
        addresses = [path, "\0" + path] if sys.platform.startswith("linux") else [path]
        for address in addresses:  # the socket file, then Linux's abstract socket of that name
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(timeout)
                try:
                    s.connect(address)
                    return True
                except OSError:
                    pass
        if host == "unix":
            return False
        host = "localhost"
    try:
        socket.create_connection((host, 6000 + num), timeout=timeout).close()
        return True
    except OSError:
        return False


@contextmanager
def _render_window_class(off_screen: bool) -> Iterator[None]:
    """While a plotter is made: EGL off-screen on Linux (unless ``VTK_DEFAULT_OPENGL_WINDOW``
    names another class); for a window, no off-screen-only class, so that VTK opens a real one."""
    old = os.environ.get(_VTK_WINDOW)
    if off_screen and sys.platform.startswith("linux"):
        os.environ.setdefault(_VTK_WINDOW, "vtkEGLRenderWindow")
    elif not off_screen and old in _OFF_SCREEN_WINDOWS:
        del os.environ[_VTK_WINDOW]
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(_VTK_WINDOW, None)
        else:
            os.environ[_VTK_WINDOW] = old


def to_pyvista(mesh: QuadMesh):
    """A ``pyvista.PolyData`` of the quads with cell arrays ``scaled_jacobian`` and ``face_id``."""
    pv = _pv()
    faces = np.hstack([np.full((len(mesh.quads), 1), 4), mesh.quads]).ravel()
    poly = pv.PolyData(np.asarray(mesh.points), faces)
    poly.cell_data["scaled_jacobian"] = mesh.scaled_jacobian()
    poly.cell_data["face_id"] = np.asarray(mesh.face_ids)
    return poly


def worst_quads(mesh: QuadMesh, n: int) -> np.ndarray:
    """Indices of the ``n`` quads of lowest scaled Jacobian, worst first (ties by index)."""
    if n < 1:
        raise OptionError(f"the number of worst quads must be 1 or more, got {n}")
    sj = mesh.scaled_jacobian()
    return np.argsort(sj, kind="stable")[: min(n, len(sj))]


def worst_bounds(mesh: QuadMesh, quads: np.ndarray, margin: float = 2.0) -> tuple[float, ...]:
    """``(xmin, xmax, ymin, ymax, zmin, zmax)``: the box around ``quads`` grown by ``margin``
    times its own size on each side (at least by their longest edge), for the camera."""
    pts = np.asarray(mesh.points)[mesh.quads[quads]].reshape(-1, 3)
    lo, hi = pts.min(0), pts.max(0)
    edge = np.linalg.norm(pts.reshape(-1, 4, 3) - np.roll(pts.reshape(-1, 4, 3), 1, axis=1), axis=2).max()
    pad = np.maximum(margin * (hi - lo), edge)
    lo, hi = lo - pad, hi + pad
    return tuple(float(v) for pair in zip(lo, hi) for v in pair)


def histogram(mesh: QuadMesh, target: str | os.PathLike, bins: int = 40) -> None:
    """Write a PNG histogram of the quads' scaled Jacobian to ``target`` (whole or not at all):
    counts on a log scale (the few bad quads are what matters), the minimum and the mean
    marked, the quad count and the irregular share in the title. Needs no display."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    target = Path(target)
    if target.suffix.lower() != ".png":
        raise OptionError(f"a histogram is a .png, got {target.name!r}")
    q = mesh.quality()
    sj = mesh.scaled_jacobian()
    fig = Figure(figsize=(7, 4), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.hist(sj, bins=np.linspace(min(0.0, float(sj.min())), 1.0, bins + 1), color="#3b6ea5", edgecolor="white", linewidth=0.4)
    ax.set_yscale("log")
    ax.axvline(q["min"], color="#c0392b", linestyle="--", label=f"min {q['min']:.3f}")
    ax.axvline(q["mean"], color="#27ae60", linestyle="-", label=f"mean {q['mean']:.3f}")
    ax.set_xlabel("scaled Jacobian")
    ax.set_ylabel("quads")
    ax.set_title(f"{q['quads']} quads, irregular share {q['irregular']:.3f}, below 0.3: {100 * q['below_0.3']:.1f}%")
    ax.legend(loc="upper left")
    fig.tight_layout()
    canvas.draw()
    _save_image(np.asarray(canvas.buffer_rgba())[..., :3].copy(), target)


def png_bytes(mesh: QuadMesh, color: str = "quality", window_size: tuple[int, int] = (800, 600)) -> bytes:
    """An off-screen picture of the mesh as PNG bytes (what a notebook shows for a mesh)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(_render(mesh, color=color, window_size=window_size)).save(buf, format="PNG")
    return buf.getvalue()


def _save_image(image: np.ndarray, target: Path) -> None:
    """Write an ``(h, w, 3) uint8`` image to ``target`` through a temporary file beside it."""
    from PIL import Image

    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        Image.fromarray(image).save(tmp, format=SCREENSHOT_SUFFIXES[target.suffix.lower()])
        from .io import default_file_mode

        os.chmod(tmp, default_file_mode())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def show(
    mesh: QuadMesh,
    *,
    color: str = "quality",
    screenshot: str | os.PathLike | None = None,
    title: str = "dmsh_cad",
    worst: int | None = None,
) -> None:
    """Open a window showing the quads with edges (blocks until it is closed), or render
    off-screen to ``screenshot`` (a ``.png``, ``.jpg``, ``.bmp`` or ``.tif``, written whole or
    not at all). With ``worst``, the ``worst`` quads of lowest scaled Jacobian are drawn in red
    with thick edges and the camera frames them (:func:`worst_bounds`).

    Raises:
        DisplayMissing: a window is asked for and there is no display.
        OptionError: a screenshot suffix not in :data:`SCREENSHOT_SUFFIXES`, ``worst`` below 1.
    """
    off = screenshot is not None
    if off and Path(screenshot).suffix.lower() not in SCREENSHOT_SUFFIXES:
        raise OptionError(
            f"cannot write a screenshot to {Path(screenshot).name!r}: use "
            + ", ".join(SCREENSHOT_SUFFIXES)
        )
    if worst is not None and worst < 1:
        raise OptionError(f"worst must be 1 or more, got {worst}")
    if not off and (reason := window_unavailable()):
        raise DisplayMissing(f"{reason}: pass screenshot= to render off-screen")
    if off:
        _save_image(_render(mesh, color=color, title=title, worst=worst), Path(screenshot))
        return
    plotter = _plotter(mesh, off_screen=False, color=color, title=title, worst=worst)
    plotter.show(title=title)


def _render(mesh: QuadMesh, *, color: str = "quality", title: str = "dmsh_cad", worst: int | None = None, window_size=(1200, 900)) -> np.ndarray:
    """The picture :func:`show` draws, rendered off-screen: ``(h, w, 3) uint8``."""
    plotter = _plotter(mesh, off_screen=True, color=color, title=title, worst=worst, window_size=window_size)
    try:
        return np.asarray(plotter.screenshot(None, return_img=True))
    finally:
        plotter.close()


def _plotter(mesh: QuadMesh, *, off_screen: bool, color: str, title: str, worst: int | None, window_size=(1200, 900)):
    pv = _pv()
    poly = to_pyvista(mesh)
    with _render_window_class(off_screen):
        plotter = pv.Plotter(off_screen=off_screen, window_size=window_size, title=title)
    if color == "face":
        plotter.add_mesh(poly, scalars="face_id", show_edges=True, cmap="tab20", show_scalar_bar=False)
    else:
        plotter.add_mesh(poly, scalars="scaled_jacobian", show_edges=True, cmap="viridis", clim=(0, 1), scalar_bar_args={"title": "scaled Jacobian"})
    q = mesh.quality()
    text = f"{q['quads']} quads   min SJ {q['min']:.3f}   mean {q['mean']:.3f}"
    if mesh.is_planar:
        plotter.view_xy()
    else:
        plotter.view_isometric()
    if worst is not None:
        bad = worst_quads(mesh, worst)
        plotter.add_mesh(poly.extract_cells(bad), color="red", show_edges=True, edge_color="darkred", line_width=4)
        plotter.reset_camera(bounds=worst_bounds(mesh, bad))
        sj = poly.cell_data["scaled_jacobian"]
        text += f"\n{len(bad)} worst: " + ", ".join(f"{sj[i]:.3f}" for i in bad[:8]) + (" ..." if len(bad) > 8 else "")
    plotter.add_text(text, font_size=10)
    return plotter
