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
    fracs, params, xyzs = {}, {}, {}
    for e in model.edges:
        sp = spacing.get(e.index)
        n = int(counts[e.index])
        fr = None if sp is None else node_fractions(sp, n)
        if fractions is not None and e.index in fractions:
            fr = fractions[e.index]
        fracs[e.index] = np.arange(n + 1) / n if fr is None else np.asarray(fr, dtype=float)
        params[e.index], xyzs[e.index] = ob.sample_edge(model, e.index, n, fr)
    open_spikes(model, fracs, params, xyzs)
    for e in model.edges:
        off[e.index + 1] = off[e.index] + len(params[e.index]) - 2
    ends = np.array([e.vertices for e in model.edges], dtype=np.int64).reshape(-1, 2)
    xyz = np.concatenate([model.vertices] + [xyzs[e.index][1:-1] for e in model.edges])
    return EdgeSampling(np.asarray(counts, dtype=np.int64), params, off, ends, xyz)


#: two edges of a wire whose first chords from the vertex they share meet at less than this
#: angle make a spike (:func:`open_spikes`)
SPIKE_ANGLE = np.deg2rad(10.0)
#: the first segment of an edge at a spike may shrink to these shares of its length (no more:
#: at half its length its nodes stand half a segment off the other edge's all along the wedge,
#: and the quads that fill it are slivers; the M6 screw's 2.2-degree thread run-out: 0.033)
SPIKE_SHRINK = (0.625, 0.75, 0.875, 1.0)


def _spike_pairs(model: ob.BRepModel, xyzs) -> list[tuple[float, int, int, int]]:
    """``(angle, vertex, edge, edge)`` of every two edges consecutive in a wire whose first
    chords from their shared vertex meet at less than :data:`SPIKE_ANGLE`, sharpest first."""
    out = set()
    for f in model.faces:
        for w in f.wires:
            es = [ei for ei, _ in w if not model.edges[ei].degenerate]
            for a, b in zip(es, es[1:] + es[:1]):
                ea, eb = model.edges[a], model.edges[b]
                if a == b or len(xyzs[a]) < 3 or len(xyzs[b]) < 3:
                    continue
                for v in set(ea.vertices) & set(eb.vertices):
                    if ea.vertices[0] == ea.vertices[1] or eb.vertices[0] == eb.vertices[1]:
                        continue
                    ang = _chord_angle(model.vertices[v], _first(ea, v, xyzs[a]), _first(eb, v, xyzs[b]))
                    if ang < SPIKE_ANGLE:
                        out.add((ang, int(v), *sorted((int(a), int(b)))))
    return sorted(out)


def _first_index(edge, v: int, nodes: int) -> int:
    """The index, among the edge's ``nodes`` nodes, of the one next to its vertex ``v``."""
    return 1 if edge.vertices[0] == v else nodes - 2


def _first(edge, v: int, xyz: np.ndarray) -> np.ndarray:
    """The edge's node next to its vertex ``v``."""
    return xyz[_first_index(edge, v, len(xyz))]


def _chord_angle(at: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
    a, b = p - at, q - at
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0 or nb == 0:
        return np.pi
    return float(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0)))


def open_spikes(model: ob.BRepModel, fracs: dict, params: dict, xyzs: dict) -> None:
    """At a spike (:func:`_spike_pairs`) the quad in the corner can be no better than the
    angle between the two first chords, and on curved edges that angle depends on where the
    first nodes lie: each edge's first node moves toward the vertex (to one of
    :data:`SPIKE_SHRINK` of its segment) where that opens the angle most. Counts, and so
    parity, are unchanged; every edge is still sampled once, each end moved at most once.
    Updates ``fracs``, ``params`` and ``xyzs`` in place."""
    done: set[tuple[int, int]] = set()
    for ang, v, a, b in _spike_pairs(model, xyzs):
        at = model.vertices[v]
        options = []
        for e in (a, b):
            ed = model.edges[e]
            k = _first_index(ed, v, len(fracs[e]))
            end = 0.0 if ed.vertices[0] == v else 1.0
            if (e, k) in done:
                options.append([(1.0, _first(ed, v, xyzs[e]), k, fracs[e][k])])
                continue
            fs = end + np.array(SPIKE_SHRINK) * (fracs[e][k] - end)
            order = np.argsort(fs)
            _, pts = ob.sample_edge(model, e, len(fs) + 1, np.r_[0.0, fs[order], 1.0])
            at_f = dict(zip(order, pts[1:-1]))
            options.append([(s, at_f[i], k, fs[i]) for i, s in enumerate(SPIKE_SHRINK)])
        best = max(
            ((_chord_angle(at, pa, pb), sa == 1.0 and sb == 1.0, (a, ka, fa), (b, kb, fb)) for sa, pa, ka, fa in options[0] for sb, pb, kb, fb in options[1]),
            key=lambda t: (t[0], t[1]),
        )
        if best[0] <= ang + SPIKE_GAIN:
            continue
        for e, k, f in best[2:]:
            done.add((e, k))
            if f != fracs[e][k]:
                fracs[e] = fracs[e].copy()
                fracs[e][k] = f
                params[e], xyzs[e] = ob.sample_edge(model, e, len(fracs[e]) - 1, fracs[e])


#: the least gain in angle (radians) worth moving a spike's first nodes
SPIKE_GAIN = np.deg2rad(0.1)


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
