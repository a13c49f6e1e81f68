"""The CAD-kernel side of dmsh-cad: the only package that imports OCP.

It hands back plain numpy dataclasses (:mod:`occ_bridge.model`); OCP is imported lazily inside
the functions, so importing this package is cheap.
"""

from ._load import (
    fragment,
    fragment_named,
    load_shape,
    load_shape_named,
    load_step,
    load_step_named,
)
from ._occ import (
    OccError,
    cast_to_face,
    corner_angles,
    extract_model,
    face_mean_normal,
    face_uv_loops,
    lift_to_face,
    project_to_edge,
    project_to_face,
    sample_edge,
    sample_face,
    surface_metric,
    surface_normals,
    uv_to_xyz,
)
from ._params import edge_parameters, edge_points, edge_uv, surface_points_normals
from .model import BRepModel, EdgeData, FaceData, NamedShape, ShapeNames

__all__ = [
    "OccError",
    "cast_to_face",
    "corner_angles",
    "BRepModel",
    "edge_parameters",
    "edge_points",
    "edge_uv",
    "EdgeData",
    "FaceData",
    "extract_model",
    "face_mean_normal",
    "face_uv_loops",
    "fragment",
    "fragment_named",
    "lift_to_face",
    "load_shape",
    "load_shape_named",
    "load_step",
    "load_step_named",
    "NamedShape",
    "project_to_edge",
    "project_to_face",
    "ShapeNames",
    "sample_edge",
    "sample_face",
    "surface_metric",
    "surface_normals",
    "surface_points_normals",
    "uv_to_xyz",
]
