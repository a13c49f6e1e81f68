"""CadQuery plugin: ``import dmsh_cad.cadquery`` adds ``Workplane.quad_mesh``.

>>> import cadquery as cq
>>> import dmsh_cad.cadquery  # noqa: F401
>>> mesh = cq.Workplane().box(10, 10, 5).quad_mesh(size=2.0)
"""

from __future__ import annotations

from .errors import DependencyMissing

try:
    import cadquery as _cq
except ImportError as exc:  # pragma: no cover - cadquery is a runtime dependency
    raise DependencyMissing("the CadQuery plugin needs cadquery: pip install cadquery==2.8.0") from exc

from .surface import mesh_shape


def _quad_mesh(self, size: float | None = None, **options):
    """All-quad surface mesh of this Workplane's solids: every option of
    :func:`dmsh_cad.mesh_shape` (``method``, ``workers``, ``executor``, ``order``,
    ``face_sizes``, ``size_field``, ...)."""
    return mesh_shape(self, size, **options)


_cq.Workplane.quad_mesh = _quad_mesh
