"""Pole of inaccessibility: the interior point farthest from the boundary."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from shapely.ops import polylabel

__all__ = ["pole_of_inaccessibility"]


def pole_of_inaccessibility(
    outer: np.ndarray, holes: Sequence[np.ndarray] = (), tolerance: float | None = None
) -> tuple[np.ndarray, float]:
    """The point of the region farthest from its boundary, and that distance.

    Args:
        outer: ``(n, 2)`` outer loop.
        holes: hole loops.
        tolerance: precision of the search (default 1e-3 of the region's size).

    Returns:
        ``((2,) point, radius)``.
    """
    poly = shapely.Polygon(outer, list(holes))
    if tolerance is None:
        tolerance = 1e-3 * float(np.ptp(np.asarray(outer), axis=0).max())
    p = polylabel(poly, tolerance=tolerance)
    return np.array([p.x, p.y]), float(poly.exterior.distance(p) if not holes else poly.boundary.distance(p))
