"""PyVista view of a quad mesh, coloured by scaled Jacobian or by CAD face."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import DependencyMissing
from .mesh import QuadMesh

__all__ = ["to_pyvista", "show"]


def _pv():
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import pyvista as pv
    except ImportError as exc:  # pragma: no cover - pyvista is a runtime dependency
        raise DependencyMissing("viewing needs pyvista: pip install pyvista") from exc
    return pv


def to_pyvista(mesh: QuadMesh):
    """A ``pyvista.PolyData`` of the quads with cell arrays ``scaled_jacobian`` and ``face_id``."""
    pv = _pv()
    faces = np.hstack([np.full((len(mesh.quads), 1), 4), mesh.quads]).ravel()
    poly = pv.PolyData(np.asarray(mesh.points), faces)
    poly.cell_data["scaled_jacobian"] = mesh.scaled_jacobian()
    poly.cell_data["face_id"] = np.asarray(mesh.face_ids)
    return poly


def show(mesh: QuadMesh, *, color: str = "quality", screenshot: str | os.PathLike | None = None) -> None:
    """Open a window (or render off-screen to ``screenshot``) showing the quads with edges."""
    pv = _pv()
    poly = to_pyvista(mesh)
    off = screenshot is not None
    plotter = pv.Plotter(off_screen=off, window_size=(1200, 900))
    if color == "face":
        plotter.add_mesh(poly, scalars="face_id", show_edges=True, cmap="tab20", show_scalar_bar=False)
    else:
        plotter.add_mesh(poly, scalars="scaled_jacobian", show_edges=True, cmap="viridis", clim=(0, 1), scalar_bar_args={"title": "scaled Jacobian"})
    q = mesh.quality()
    plotter.add_text(f"{q['quads']} quads   min SJ {q['min']:.3f}   mean {q['mean']:.3f}", font_size=10)
    if mesh.is_planar:
        plotter.view_xy()
    else:
        plotter.view_isometric()
    if off:
        Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
        plotter.screenshot(str(screenshot))
        plotter.close()
    else:  # pragma: no cover - needs a display
        plotter.show()
