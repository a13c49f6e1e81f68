"""The sampling stage: every CAD edge sampled once, every node given one global id.

Node ids: the model's vertices first, then each edge's interior nodes in edge order, then the
*virtual* nodes (nodes of cuts inside faces, which no other face sees) in the order the frames
stage makes them. A node is named by a key ``(edge, j)`` (the j-th node of that edge, its
vertices being j = 0 and j = n) or ``("v", i)`` (the i-th virtual node); :meth:`EdgeSampling.node_id`
turns keys into ids. Nothing is ever merged by coordinates.

The chords between a face's nodes are its boundary for the planar meshers. Where two of them
cross in the face's UV although the curves they stand for do not (a coarse chord across a
sliver, a pcurve bent more than its 3D edge), the edges of those chords are refined
(:func:`crossing_chord_edges`), by an even number of segments so that no face's parity changes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import shapely

import occ_bridge as ob

from .sizing import node_fractions

__all__ = ["EdgeSampling", "sample_edges", "crossing_chord_edges", "refined_counts"]

#: at most this many rounds of refining edges whose chords cross (each about doubles them)
REFINE_ROUNDS = 4
#: points per chord at which a pcurve is evaluated to tell whether the curves cross, or only
#: their chords
CURVE_SAMPLES = 8
#: of two crossing chords, the one whose sag (its curve's distance from it) is under this share
#: of the other's is left as it is: the other one's edge is the coarse one
SAG_SHARE = 0.25

Key = tuple  # (edge index, j) or ("v", i)


@dataclass(frozen=True, eq=False)
class EdgeSampling:
    """Every edge's nodes, sampled once.

    Attributes:
        counts: ``(E,)`` int64 segment count of each edge.
        params: edge index -> ``(n + 1,)`` curve parameters of its nodes.
        offsets: ``(E + 1,)`` int64: edge ``e``'s interior node ``j`` (1 <= j < n) has id
            ``offsets[e] + j - 1``; ``offsets[-1]`` is the first virtual node's id.
        ends: ``(E, 2)`` int64 vertex ids at the two ends of each edge.
        xyz: ``(offsets[-1], 3)`` float64 model-space positions of the vertex and edge nodes.
    """

    counts: np.ndarray
    params: dict[int, np.ndarray]
    offsets: np.ndarray
    ends: np.ndarray
    xyz: np.ndarray

    def node_id(self, key: Key) -> int:
        """The global id of the node named ``key``."""
        ei, j = key
        if ei == "v":
            return int(self.offsets[-1] + j)
        if j == 0:
            return int(self.ends[ei, 0])
        if j == self.counts[ei]:
            return int(self.ends[ei, 1])
        return int(self.offsets[ei] + j - 1)

    def node_ids(self, keys: Iterable[Key]) -> list[int]:
        """:meth:`node_id` of each key."""
        return [self.node_id(k) for k in keys]


def sample_edges(
    model: ob.BRepModel,
    counts: np.ndarray,
    spacing: Mapping[int, tuple[np.ndarray, np.ndarray]],
    fractions: Mapping[int, np.ndarray] | None = None,
) -> EdgeSampling:
    """Sample every edge once: ``counts[e]`` segments at the given arc-length ``fractions``
    where there are some, else placed by the edge's size field where ``spacing`` has it
    (graded edges, :func:`dmsh_cad.sizing.node_fractions`), else evenly.

    Without ``fractions``, edges whose chords cross in a face's UV where their curves do not
    are refined (:func:`crossing_chord_edges`, :func:`refined_counts`; at most
    :data:`REFINE_ROUNDS` rounds), so the sampling's ``counts`` may exceed ``counts``; every
    face's parity is the same. With ``fractions`` (the final sampling of counts chosen on a
    refined one) the counts are kept as given.
    """
    sampling = _sample(model, counts, spacing, fractions)
    if fractions is not None:
        return sampling
    for _ in range(REFINE_ROUNDS):
        edges = crossing_chord_edges(model, sampling)
        if not edges:
            break
        sampling = _sample(model, refined_counts(sampling.counts, edges), spacing, None)
    return sampling


def refined_counts(counts: np.ndarray, edges: Iterable[int]) -> np.ndarray:
    """``counts`` with each of ``edges`` about doubled: ``n -> n + 2 ceil(n / 2)``, an even
    number more, so that the boundary total of every face keeps its parity."""
    out = np.array(counts, dtype=np.int64)
    for e in edges:
        out[e] += 2 * ((int(out[e]) + 1) // 2)
    return out


def _sample(model: ob.BRepModel, counts, spacing, fractions) -> EdgeSampling:
    V = len(model.vertices)
    off = np.zeros(len(model.edges) + 1, dtype=np.int64)
    off[0] = V
    params, xyz_parts = {}, [model.vertices]
    for e in model.edges:
        sp = spacing.get(e.index)
        n = int(counts[e.index])
        fr = None if sp is None else node_fractions(sp, n)
        if fractions is not None and e.index in fractions:
            fr = fractions[e.index]
        tt, xyz = ob.sample_edge(model, e.index, n, fr)
        params[e.index] = tt
        xyz_parts.append(xyz[1:-1])
        off[e.index + 1] = off[e.index] + len(tt) - 2
    ends = np.array([e.vertices for e in model.edges], dtype=np.int64).reshape(-1, 2)
    return EdgeSampling(np.asarray(counts, dtype=np.int64), params, off, ends, np.concatenate(xyz_parts))


def crossing_chord_edges(model: ob.BRepModel, sampling: EdgeSampling) -> set[int]:
    """The edges to refine: of every two chords of one face that cross in its UV (chords of
    one loop or of two, not adjacent, not merely meeting at a node both end at) where the
    curves they stand for do not cross, the edge of each chord whose sag is at least
    :data:`SAG_SHARE` of the other's. Chords whose curves do cross (a face whose UV loops are
    not simple: another frame may still suit it) and chords of degenerate edges are left."""
    out: set[int] = set()
    for f in model.faces:
        out |= _face_crossings(model, f.index, sampling)
    return out


def _chords(loops, sampling: EdgeSampling):
    """Every chord of a face's UV loops: ``(a, b)`` ``(m, 2)`` ends, and per chord its loop,
    position in the loop, edge and the ids of its two ends."""
    a, b, meta = [], [], []
    for w, (uv, keys) in enumerate(loops):
        n = len(uv)
        if n < 2:
            continue
        ids = sampling.node_ids(keys)
        for i in range(n):
            a.append(uv[i])
            b.append(uv[(i + 1) % n])
            meta.append((w, i, keys[i][0], ids[i], ids[(i + 1) % n]))
    return np.array(a).reshape(-1, 2), np.array(b).reshape(-1, 2), meta


def _meet_beyond_shared(g1, g2, ends1: dict, ends2: dict) -> bool:
    """Whether two intersecting polylines (``ends``: node id -> its position) meet anywhere
    but at a node both end at (loops touching at a vertex, a wire visiting one twice)."""
    shared = set(ends1) & set(ends2)
    if not shared:
        return True
    inter = shapely.intersection(g1, g2)
    tol = 1e-6 * max(shapely.length(g1), shapely.length(g2))
    near = shapely.buffer(shapely.multipoints([p for k in shared for p in (ends1[k], ends2[k])]), tol)
    return not shapely.covered_by(inter, near)


def _face_crossings(model: ob.BRepModel, face: int, sampling: EdgeSampling) -> set[int]:
    loops = ob.face_uv_loops(model, face, sampling.params)
    a, b, meta = _chords(loops, sampling)
    if len(a) < 4:
        return set()
    lines = shapely.linestrings(np.stack([a, b], axis=1))
    i, j = shapely.STRtree(lines).query(lines, predicate="intersects")
    pairs = []
    sizes = {w: len(uv) for w, (uv, _) in enumerate(loops)}
    for p, q in zip(i.tolist(), j.tolist()):
        (wp, ip, ep, *_), (wq, iq, eq, *_) = meta[p], meta[q]
        if p >= q or model.edges[ep].degenerate or model.edges[eq].degenerate:
            continue
        if wp == wq and (iq - ip) % sizes[wp] in (1, sizes[wp] - 1):
            continue  # adjacent chords of one loop
        ends_p = {meta[p][3]: a[p], meta[p][4]: b[p]}
        ends_q = {meta[q][3]: a[q], meta[q][4]: b[q]}
        if _meet_beyond_shared(lines[p], lines[q], ends_p, ends_q):
            pairs.append((p, q))
    if not pairs:
        return set()
    # the curves themselves: each chord's stretch of its pcurve, CURVE_SAMPLES points
    D = CURVE_SAMPLES
    edges = {ei for w in model.faces[face].wires for ei, _ in w}
    dense = {}
    for e in edges:
        t = sampling.params[e]
        sub = t[:-1, None] + (t[1:] - t[:-1])[:, None] * (np.arange(D) / D)[None, :]
        dense[e] = np.concatenate([sub.ravel(), t[-1:]])
    dloops = ob.face_uv_loops(model, face, dense)

    def curve(k):
        w, pos = meta[k][0], meta[k][1]
        uv = dloops[w][0]
        return uv[(pos * D + np.arange(D + 1)) % len(uv)]

    def sag(k, c):
        d = b[k] - a[k]
        length = float(np.hypot(*d))
        if length == 0.0:
            return 0.0
        return float(np.abs(d[0] * (c[:, 1] - a[k][1]) - d[1] * (c[:, 0] - a[k][0])).max() / length)

    out: set[int] = set()
    for p, q in pairs:
        cp, cq = curve(p), curve(q)
        gp, gq = shapely.linestrings(cp), shapely.linestrings(cq)
        ends_p = {meta[p][3]: cp[0], meta[p][4]: cp[-1]}
        ends_q = {meta[q][3]: cq[0], meta[q][4]: cq[-1]}
        if shapely.intersects(gp, gq) and _meet_beyond_shared(gp, gq, ends_p, ends_q):
            continue  # the curves cross too: no sampling makes these loops simple
        sp, sq = sag(p, cp), sag(q, cq)
        top = max(sp, sq)
        for k, s in ((p, sp), (q, sq)):
            if s >= SAG_SHARE * top:
                out.add(meta[k][2])
    return out
