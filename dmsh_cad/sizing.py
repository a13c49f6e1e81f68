"""Sizing: a segment count per B-rep edge from a global size, curvature and short features."""

from __future__ import annotations

import numpy as np

from occ_bridge.model import BRepModel

__all__ = ["default_size", "edge_segments"]


def default_size(model: BRepModel) -> float:
    """The global target edge length when the user gives none: 1/25 of the bounding diagonal."""
    return model.diagonal / 25.0


def edge_segments(
    model: BRepModel,
    size: float,
    *,
    chord_angle: float = np.deg2rad(22.5),
    min_size: float | None = None,
) -> np.ndarray:
    """``(E,)`` segment count per edge, at least 1.

    The local size on an edge is the global ``size``, limited by curvature so that one segment
    turns by at most ``chord_angle`` (16 segments per full circle), and never below ``min_size``
    (default ``size / 20``). Degenerate edges get 1 (they carry no nodes of their own).
    """
    min_size = size / 20.0 if min_size is None else min_size
    out = np.ones(len(model.edges), dtype=np.int64)
    for e in model.edges:
        if e.degenerate or e.length <= 0:
            continue
        kmax = float(np.max(e.curvature)) if len(e.curvature) else 0.0
        h = size
        if kmax > 0:
            h = min(h, chord_angle / kmax)
        h = max(h, min_size)
        out[e.index] = max(1, int(np.ceil(e.length / h - 1e-9)))
    return out
