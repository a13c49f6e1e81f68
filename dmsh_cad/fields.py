"""Ready size fields for ``size_field=`` (:func:`dmsh_cad.mesh_step`), as Gmsh's Distance,
Threshold and Min fields are.

A size field is any vectorised callable ``h(xyz) -> sizes``: ``(N, 3)`` points in, ``(N,)``
positive sizes out. The fields here are such callables, built from distances:

* :class:`Distance` — the distance to points, and to CAD edges and faces of the model being
  meshed (given by index: they are sampled when the mesh starts, :meth:`Distance.bind`);
* :func:`threshold` — ``size_min`` within ``dist_min`` of it, ``size_max`` beyond
  ``dist_max``, linear between (Gmsh's Threshold);
* :func:`growing` — ``size`` at distance 0, growing by ``growth`` per unit of distance, at most
  ``size_max`` (a boundary layer's grading);
* :func:`minimum` — the smallest of several fields (Gmsh's Min).

>>> from dmsh_cad import fields
>>> h = fields.threshold(fields.Distance(points=[[0, 0, 0]]), 0.1, 1.0, 0.5, 5.0)
>>> h([[0, 0, 0], [10, 0, 0]]).tolist()
[0.1, 1.0]

The sizes are those of the nodes on the CAD edges: a face's interior follows its boundary
(the planar meshers grade between the sizes around it), so a field is seen where it meets
edges.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .errors import OptionError

__all__ = ["Distance", "threshold", "growing", "minimum", "bind"]

Field = Callable[[np.ndarray], np.ndarray]


class Distance:
    """The distance from a point to the nearest of ``points`` and of the model's ``edges`` and
    ``faces`` (indices, as :meth:`dmsh_cad.QuadMesh.face_ids` and ``dmsh-cad info`` number
    them). Edges and faces are sampled at ``spacing`` (default: the global size / 10) when the
    mesh starts; the distance to a sampled set is within about half that spacing of the
    true one."""

    def __init__(self, points=None, *, edges: Sequence[int] = (), faces: Sequence[int] = (), spacing: float | None = None):
        pts = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise OptionError(f"Distance points must be an (N, 3) array of finite numbers, got shape {pts.shape}")
        if len(pts) == 0 and not edges and not faces:
            raise OptionError("a Distance needs points, edges or faces to measure from")
        if spacing is not None and not (np.isfinite(spacing) and spacing > 0):
            raise OptionError(f"Distance spacing must be a positive number, got {spacing!r}")
        self.points, self.edges, self.faces, self.spacing = pts, tuple(edges), tuple(faces), spacing
        self._tree = None if (self.edges or self.faces) else _tree(pts)

    def bind(self, model, size: float) -> Distance:
        """This distance with the model's edges and faces sampled (a new object; this one is
        left as it was, so one field serves several models)."""
        import occ_bridge as ob

        spacing = size / 10.0 if self.spacing is None else self.spacing
        clouds = [self.points]
        for e in self.edges:
            if not (isinstance(e, (int, np.integer)) and 0 <= e < len(model.edges)):
                raise OptionError(f"Distance: no edge {e!r}: the model has edges 0 to {len(model.edges) - 1}")
            n = int(np.clip(np.ceil(model.edges[e].length / spacing), 1, 100_000))
            clouds.append(ob.sample_edge(model, int(e), n)[1])
        for f in self.faces:
            if not (isinstance(f, (int, np.integer)) and 0 <= f < len(model.faces)):
                raise OptionError(f"Distance: no face {f!r}: the model has faces 0 to {len(model.faces) - 1}")
            clouds.append(ob.sample_face(model, int(f), spacing))
        out = Distance.__new__(Distance)
        out.points, out.edges, out.faces, out.spacing = np.concatenate(clouds), (), (), spacing
        out._tree = _tree(out.points)
        return out

    def __call__(self, xyz) -> np.ndarray:
        if self._tree is None:
            raise OptionError("a Distance to edges or faces is measured on a model: pass it to mesh_step (or call bind(model, size))")
        d, _ = self._tree.query(np.asarray(xyz, dtype=np.float64).reshape(-1, 3))
        return d


def _tree(points: np.ndarray):
    from scipy.spatial import cKDTree

    return cKDTree(points)


def threshold(distance: Field, size_min: float, size_max: float, dist_min: float, dist_max: float) -> Field:
    """``size_min`` where ``distance <= dist_min``, ``size_max`` where ``distance >= dist_max``,
    linear in between (Gmsh's Threshold field)."""
    _positive(size_min=size_min, size_max=size_max)
    if not (0 <= dist_min < dist_max):
        raise OptionError(f"threshold needs 0 <= dist_min < dist_max, got {dist_min}, {dist_max}")

    def field(xyz):
        t = np.clip((np.asarray(distance(xyz)) - dist_min) / (dist_max - dist_min), 0.0, 1.0)
        return size_min + t * (size_max - size_min)

    return _Bound(field, [distance], lambda parts: threshold(parts[0], size_min, size_max, dist_min, dist_max))


def growing(distance: Field, size: float, growth: float, size_max: float = np.inf) -> Field:
    """``size + growth * distance``, at most ``size_max``: fine at the feature, coarser away
    from it at a fixed rate."""
    _positive(size=size)
    if not (np.isfinite(growth) and growth >= 0):
        raise OptionError(f"growth must be 0 or more, got {growth!r}")

    def field(xyz):
        return np.minimum(size + growth * np.asarray(distance(xyz)), size_max)

    return _Bound(field, [distance], lambda parts: growing(parts[0], size, growth, size_max))


def minimum(*fields: Field) -> Field:
    """The smallest of the fields at each point (Gmsh's Min field)."""
    if not fields:
        raise OptionError("minimum needs at least one field")

    def field(xyz):
        return np.min([np.asarray(f(xyz), dtype=np.float64) for f in fields], axis=0)

    return _Bound(field, list(fields), lambda parts: minimum(*parts))


def bind(field: Field, model, size: float) -> Field:
    """``field`` ready for ``model``: fields that measure from the model's edges and faces
    sampled on it (fields of this module), any other callable as it is."""
    return field.bind(model, size) if hasattr(field, "bind") else field


class _Bound:
    """A field made of other fields: binding it binds them."""

    def __init__(self, fn: Field, parts: list, rebuild: Callable[[list], Field]):
        self._fn, self._parts, self._rebuild = fn, parts, rebuild

    def bind(self, model, size: float) -> Field:
        return self._rebuild([bind(p, model, size) for p in self._parts])

    def __call__(self, xyz) -> np.ndarray:
        return self._fn(xyz)


def _positive(**values: float) -> None:
    for name, v in values.items():
        if not (np.isfinite(v) and v > 0):
            raise OptionError(f"{name} must be a positive number, got {v!r}")
