"""Sizing: a segment count per B-rep edge from a global size, curvature and short features."""

from __future__ import annotations

import numpy as np

from occ_bridge.model import BRepModel

__all__ = ["default_size", "edge_segments"]


def default_size(model: BRepModel) -> float:
    """The global target edge length when the user gives none: 1/25 of the bounding diagonal."""
    return model.diagonal / 25.0


def _thickness(model: BRepModel, size: float) -> np.ndarray:
    """``(E,)`` local thickness at each edge: the median over its samples of the distance, within
    any face that uses it, to the nearest edge of that face that shares no vertex with it (inf
    where there is none)."""
    from scipy.spatial import cKDTree

    import occ_bridge as ob

    pts = {}
    for e in model.edges:
        if not e.degenerate and e.length > 0:
            k = int(np.clip(np.ceil(4 * e.length / size), 8, 256))
            pts[e.index] = ob.sample_edge(model, e.index, k)[1]
    out = np.full(len(model.edges), np.inf)
    for f in model.faces:
        es = sorted({ei for w in f.wires for ei, _ in w if ei in pts})
        if len(es) < 2:
            continue
        P = np.concatenate([pts[e] for e in es])
        lab = np.concatenate([np.full(len(pts[e]), e) for e in es])
        tree = cKDTree(P)
        k = min(len(P), 48)
        for e in es:
            v = set(model.edges[e].vertices)
            d, j = tree.query(pts[e], k=k)
            d, j = np.atleast_2d(d), np.atleast_2d(j)
            other = lab[j]
            ok = np.array([[o != e and not (v & set(model.edges[o].vertices)) for o in row] for row in other])
            near = np.where(ok, d, np.inf).min(axis=1)
            near = near[np.isfinite(near)]
            if len(near):
                # the median, not the minimum: a tapering strip is sized by its typical width
                out[e] = min(out[e], float(np.median(near)))
    return out


def edge_segments(
    model: BRepModel,
    size: float,
    *,
    chord_angle: float = np.deg2rad(22.5),
    min_size: float | None = None,
    grading: float | None = None,
) -> np.ndarray:
    """``(E,)`` segment count per edge, at least 1.

    The local size on an edge is the global ``size``, limited by curvature so that one segment
    turns by at most ``chord_angle`` (16 segments per full circle), by the local thickness of
    the faces it bounds (a thin strip is not crossed by one long quad), optionally by
    ``grading`` times the size of the edges it meets at its vertices (off by default: with
    evenly spaced nodes it refines a whole long edge for one short neighbour); never below
    ``min_size`` (default ``size / 20``). Degenerate edges get 1.
    """
    min_size = size / 20.0 if min_size is None else min_size
    h = np.full(len(model.edges), float(size))
    thick = _thickness(model, size)
    for e in model.edges:
        if e.degenerate or e.length <= 0:
            continue
        kmax = float(np.max(e.curvature)) if len(e.curvature) else 0.0
        if kmax > 0:
            h[e.index] = min(h[e.index], chord_angle / kmax)
        h[e.index] = min(h[e.index], 1.5 * thick[e.index])
    h = np.maximum(h, min_size)
    # grading: an edge is at most `grading` times coarser than the edges at its vertices
    live = [e for e in model.edges if not e.degenerate and e.length > 0]
    for _ in range(8 if grading else 0):
        hv = np.full(len(model.vertices), np.inf)
        for e in live:
            for v in e.vertices:
                hv[v] = min(hv[v], h[e.index])
        changed = False
        for e in live:
            lim = grading * min(hv[e.vertices[0]], hv[e.vertices[1]])
            if h[e.index] > lim * (1 + 1e-9):
                h[e.index] = lim
                changed = True
        if not changed:
            break
    out = np.ones(len(model.edges), dtype=np.int64)
    for e in live:
        out[e.index] = max(1, int(np.ceil(e.length / h[e.index] - 1e-9)))
    return out
