"""The 2D geometry kernel: loops, predicates, quality, smoothing, triangulation.

Pure numpy and shapely; no OCP, no torch.
"""

from .cdt import triangulate_region
from .loops import edge_lengths, interior_angles, loop_defects, oriented, resample_loop, signed_area
from .poles import pole_of_inaccessibility
from .predicates import (
    points_in_region,
    quad_is_convex,
    quad_is_valid,
    region_polygon,
    segments_intersect,
    self_intersections,
)
from .quality import corner_jacobians, quality_summary, scaled_jacobian, scaled_jacobian_3d
from .smoothing import angle_based_smooth, laplacian_smooth, optimize_nodes, smooth, untangle

__all__ = [
    "triangulate_region",
    "edge_lengths",
    "interior_angles",
    "loop_defects",
    "oriented",
    "resample_loop",
    "signed_area",
    "pole_of_inaccessibility",
    "points_in_region",
    "quad_is_convex",
    "quad_is_valid",
    "region_polygon",
    "segments_intersect",
    "self_intersections",
    "corner_jacobians",
    "quality_summary",
    "scaled_jacobian",
    "scaled_jacobian_3d",
    "angle_based_smooth",
    "laplacian_smooth",
    "optimize_nodes",
    "smooth",
    "untangle",
]
