"""Plain data of a B-rep model: numpy arrays and tuples, no OCP types in the fields users read."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EdgeData", "FaceData", "ShapeNames", "NamedShape", "BRepModel"]


@dataclass(frozen=True)
class EdgeData:
    """One B-rep edge.

    Attributes:
        index: position in :attr:`BRepModel.edges`.
        length: 3D length (0 for a degenerate edge).
        vertices: indices of its first and last vertex (equal for a closed edge).
        faces: faces that use it (two on a closed shell; one for a seam or an open boundary).
        degenerate: collapsed to a point in 3D (sphere pole, cone apex).
        seam: used twice by one face (the seam of a periodic surface).
        t_range: parameter range of its 3D curve.
        curvature: ``(k,)`` curvature sampled at k evenly spaced parameters.
    """

    index: int
    length: float
    vertices: tuple[int, int]
    faces: tuple[int, ...]
    degenerate: bool
    seam: bool
    t_range: tuple[float, float]
    curvature: np.ndarray


@dataclass(frozen=True)
class FaceData:
    """One B-rep face.

    Attributes:
        index: position in :attr:`BRepModel.faces`.
        surface: surface type name (``"plane"``, ``"cylinder"``, ``"cone"``, ``"sphere"``,
            ``"torus"``, ``"bspline"``, ...).
        reversed: the face is REVERSED in the shape: its outward normal is ``-(Su x Sv)``.
        uv_bounds: ``(umin, umax, vmin, vmax)``.
        wires: each wire as ``((edge index, reversed in this wire), ...)`` in wire order, for the
            face explored FORWARD; the outer wire first.
        area: surface area.
    """

    index: int
    surface: str
    reversed: bool
    uv_bounds: tuple[float, float, float, float]
    wires: tuple[tuple[tuple[int, bool], ...], ...]
    area: float


@dataclass(frozen=True)
class ShapeNames:
    """Names the CAD gave to faces and to bodies of a shape, by face index (the
    ``TopExp.MapShapes`` order of the shape they came with, as in :attr:`BRepModel.faces`).

    Only real names are kept: the placeholders readers and writers put where a name is missing
    (empty, ``NONE``, a bare shape type like ``SOLID``, ``=>[0:1:1:2]``, ``NAUO1``, ``Open
    CASCADE STEP translator ...``) are dropped, so a face without a name has no entry here.

    Attributes:
        faces: face index -> the face's own name.
        bodies: body name -> its face indices, sorted: a named solid, shell or compound of the
            CAD (a STEP product, a build123d ``label``, a CadQuery assembly part). Bodies with
            the same name are one entry; a face may be in several bodies (a fragment's shared
            face) and in none.
    """

    faces: dict[int, str] = field(default_factory=dict)
    bodies: dict[str, tuple[int, ...]] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class NamedShape:
    """A loaded shape and the names its CAD gave its faces and bodies.

    Attributes:
        shape: the ``TopoDS_Shape``.
        names: by face index of ``shape`` (:class:`ShapeNames`).
    """

    shape: Any
    names: ShapeNames = field(default_factory=ShapeNames)


@dataclass(frozen=True, eq=False)
class BRepModel:
    """Faces, edges and vertices of a shape, and the (opaque) handles to evaluate them.

    Attributes:
        faces, edges: the topology.
        vertices: ``(V, 3)`` float64 vertex coordinates.
        bbox: ``(2, 3)`` lower and upper corners.
        handles: OCP objects (faces, edges, shape) for :mod:`occ_bridge` functions only.
        names: names of faces and bodies from the CAD (:class:`ShapeNames`; empty when it
            gave none).
    """

    faces: tuple[FaceData, ...]
    edges: tuple[EdgeData, ...]
    vertices: np.ndarray
    bbox: np.ndarray
    handles: dict[str, Any] = field(repr=False, default_factory=dict)
    names: ShapeNames = field(default_factory=ShapeNames)

    @property
    def diagonal(self) -> float:
        return float(np.linalg.norm(self.bbox[1] - self.bbox[0]))
