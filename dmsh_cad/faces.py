"""The frames stage: each CAD face becomes one or more planar blocks (or a ready patch).

Per face, the frames to try, best first (:mod:`dmsh_cad.frames` has the frames themselves):

- a closed face (a whole sphere, a closed B-spline blob): a cubed sphere cast onto it, unless
  that is poor; then fans at its poles and a band between;
- a face with a pole or apex: its polar frame; else fans at the poles and the band between;
- any other face: affinely scaled UV (metric-scaled), or the conformal band frame where a
  periodic face's circumference changes along it;
- the last resort: the plane across the face's mean normal.

A frame whose loops are not simple, or cross one another, gives way to the next one. Loops that
touch at a vertex (a hole touching the outer wire or another hole, a wire passing a vertex twice)
become one loop that visits the vertex twice (:func:`pinched_loops`): each visit is moved a little
into its own sector of the face in the planar frame, so the meshers see a simple loop, while the
node stays one node (one id, one 3D point), shared by the quads on both sides.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import shapely

import occ_bridge as ob
from agents.geometry.loops import loop_defects, signed_area

from .blocks import Block, FanCap, Patch
from .errors import GeometryError
from .frames import (
    BandFrame,
    PolarFrame,
    closed_face_quads,
    is_closed_face,
    periodic_axis,
    split_at_poles,
)
from .planar import AUTO_ACCEPT
from .quality3d import sj3
from .sampling import EdgeSampling

__all__ = ["FacePlan", "plan_face", "wrap_occ", "plane_frame", "pinched_loops", "BAND_SPREAD", "PINCH_SHIFT"]

#: a periodic face whose circumference changes by more than this factor along it is meshed in
#: its conformal band frame (:class:`dmsh_cad.frames.BandFrame`), else in affinely scaled UV
BAND_SPREAD = 1.25
#: where loops touch at a vertex, each visit of it is moved this share of its shorter segment
#: into its own sector (:func:`pinched_loops`): enough for the planar predicates to tell the
#: visits apart, little enough that the angles there change by about a degree
PINCH_SHIFT = 0.02
#: two visits of one node are the same point (loops touching there) when they are closer than
#: this share of their shorter segment (the two sides of a seam lie a period apart)
PINCH_TOL = 0.1


@dataclass
class FacePlan:
    """What the frames stage makes of one face: planar blocks to mesh, ready patches, pole
    caps, the virtual nodes (cut nodes only this face sees) named ``("v", base + i)``, and
    where the face was cut, the whole face as one block (``whole``)."""

    blocks: list[Block] = field(default_factory=list)
    patches: list[Patch] = field(default_factory=list)
    fans: list[FanCap] = field(default_factory=list)
    virtual_xyz: list[np.ndarray] = field(default_factory=list)
    #: for a face the decompose stage cut: the face as one block on the same nodes
    whole: Block | None = None


def wrap_occ(fn: Callable):
    """Call ``fn()``, turning a kernel failure into a :class:`GeometryError`: our
    :class:`occ_bridge.OccError`, and the kernel's own exceptions (``Standard_Failure`` and the
    rest, which OCP raises as plain ``Exception`` subclasses of its modules; a damaged file's
    curves raise ``Standard_ConstructionError`` when the shape is walked)."""
    try:
        return fn()
    except ob.OccError as exc:
        raise GeometryError(str(exc)) from exc
    except Exception as exc:
        if not type(exc).__module__.startswith("OCP"):
            raise
        raise GeometryError(f"the CAD kernel failed: {type(exc).__name__}: {exc}") from exc


def plane_frame(n: np.ndarray) -> np.ndarray:
    """Rows e1, e2, n: an orthonormal frame with e1 x e2 = n."""
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(n, e1), n])


def metric_frame(model: ob.BRepModel, face: int, uv: np.ndarray) -> np.ndarray:
    """2x2 matrix A with ``A @ duv`` about as long as the 3D step (mean metric of the face)."""
    G = ob.surface_metric(model, face, uv).mean(axis=0)
    try:
        L = np.linalg.cholesky(G)
    except np.linalg.LinAlgError:
        scale = np.sqrt(max(np.trace(G) / 2.0, 1e-300))
        return np.eye(2) * scale
    return L.T


def make_block(model, sampling: EdgeSampling, face, kind, a, b, loops, to2d, made="whole face") -> Block:
    """A block's planar loops (or GeometryError where they are not simple in this frame, or
    cross one another); loops touching at a vertex are made one (:func:`pinched_loops`)."""
    xs = [to2d(uv, ks) for uv, ks in loops]
    idx, start = [], 0
    for k, x in enumerate(xs):
        ids = np.arange(start, start + len(x))
        start += len(x)
        if len(x) >= 3 and (signed_area(x) > 0) != (k == 0):
            ids = ids[::-1].copy()
        idx.append(ids)
    pts = np.concatenate(xs)
    gids = np.array(sampling.node_ids(k for _, ks in loops for k in ks), dtype=np.int64)
    merged, wires = pinched_loops(pts, idx, gids)
    name = model.faces[face].surface
    for lp, ws in zip(merged, wires):
        if d := loop_defects(pts[lp]):
            raise GeometryError(f"face {face} ({name}), wire {'+'.join(map(str, ws))}: {d[0]} in its {kind} frame")
    if (c := crossing_loops(pts, merged)) is not None:
        i, j = ("+".join(map(str, wires[k])) for k in c)
        raise GeometryError(f"face {face} ({name}): wire {i} meets wire {j} in its {kind} frame")
    return Block(face, kind, a, b, tuple(loops), pts, tuple(np.asarray(lp, dtype=np.int64) for lp in merged), gids, made)


def pinched_loops(points: np.ndarray, loops, ids: np.ndarray) -> tuple[list[np.ndarray], list[list[int]]]:
    """Loops that touch at a node made one loop, and every visit of such a node moved into its
    own sector (``points`` is changed in place).

    A node is a *pinch* where two of its visits (the same global id) lie at one point (closer
    than :data:`PINCH_TOL` of their shorter segment): a hole touching the outer loop or another
    hole at a vertex, or a wire that passes a vertex twice. Two loops that pinch are spliced
    there into one that visits the node twice (the region stays on its left: an outer loop and
    a hole give an outer loop, two holes a hole). Each visit is then moved :data:`PINCH_SHIFT`
    of its shorter segment along the bisector of its sector of the region, so the loop is simple
    in the plane; the node keeps its id, and its 3D point, for both visits.

    Args:
        points: ``(n, 2)`` float64 the block's nodes in its frame.
        loops: index arrays into ``points``, the outer loop counter-clockwise first, holes
            clockwise.
        ids: ``(n,)`` int64 global node id of each point.

    Returns:
        ``(loops, wires)``: the loops after splicing (the outer first) and, per loop, the
        indices of the input loops it holds.
    """
    loops = [[int(i) for i in lp] for lp in loops]
    wires = [[k] for k in range(len(loops))]
    seg = np.zeros(len(points))
    for lp in loops:
        if len(lp) >= 2:
            d = np.linalg.norm(points[np.roll(lp, -1)] - points[lp], axis=1)
            seg[lp] = np.minimum(d, np.roll(d, 1))
    visits: dict[int, list[int]] = {}
    for lp in loops:
        for i in lp:
            visits.setdefault(int(ids[i]), []).append(i)
    pairs = []
    for vs in visits.values():
        for x, p in enumerate(vs):
            for q in vs[x + 1 :]:
                h = min(seg[p], seg[q])
                if h > 0 and np.linalg.norm(points[p] - points[q]) <= PINCH_TOL * h:
                    pairs.append((p, q))
    if not pairs:
        return [np.array(lp, dtype=np.int64) for lp in loops], wires
    for p, q in pairs:
        la = next(k for k, lp in enumerate(loops) if p in lp)
        lb = next(k for k, lp in enumerate(loops) if q in lp)
        if la == lb:
            continue  # one loop visits it twice already
        if lb < la:  # the outer loop stays first
            la, lb, p, q = lb, la, q, p
        A, B = loops[la], loops[lb]
        pa, pb = A.index(p), B.index(q)
        # ... -> p's predecessor -> q -> B around -> p -> A on: each visit keeps its own sector
        loops[la] = A[:pa] + B[pb:] + B[:pb] + A[pa:]
        wires[la] += wires[lb]
        del loops[lb], wires[lb]
    pinched = {i for pq in pairs for i in pq}
    moves = {}
    for lp in loops:
        n = len(lp)
        for k, i in enumerate(lp):
            if i not in pinched:
                continue
            prev, nxt = points[lp[k - 1]] - points[i], points[lp[(k + 1) % n]] - points[i]
            # the region's angle at this visit, swept counter-clockwise from the next segment
            ang = np.arctan2(nxt[0] * prev[1] - nxt[1] * prev[0], nxt @ prev)
            ang = ang + 2 * np.pi if ang <= 0 else ang
            t = nxt / np.linalg.norm(nxt)
            c, s = np.cos(ang / 2), np.sin(ang / 2)
            step = PINCH_SHIFT * min(np.linalg.norm(prev), np.linalg.norm(nxt))
            moves[i] = points[i] + step * np.array([c * t[0] - s * t[1], s * t[0] + c * t[1]])
    for i, p in moves.items():
        points[i] = p
    return [np.array(lp, dtype=np.int64) for lp in loops], wires


def crossing_loops(points: np.ndarray, loops) -> tuple[int, int] | None:
    """The first two loops (indices) that touch or cross, or None."""
    if len(loops) < 2:
        return None
    rings = [shapely.LinearRing(points[lp]) for lp in loops]
    i, j = shapely.STRtree(rings).query(rings, predicate="intersects")
    hit = sorted((int(a), int(b)) for a, b in zip(i, j) if a < b)
    return hit[0] if hit else None


def uv_block(model, sampling, face, loops, made="whole face") -> Block:
    """The face in metric-scaled UV, or in its conformal band frame where a periodic face's
    circumference changes by more than :data:`BAND_SPREAD` along it."""
    uv_all = np.concatenate([uv for uv, _ in loops])
    axis = periodic_axis(model, face, loops)
    if axis is not None:
        b = model.faces[face].uv_bounds
        lo, hi = (b[0], b[1]) if axis == 0 else (b[2], b[3])
        along = uv_all[:, 1 - axis]
        bf = wrap_occ(lambda: BandFrame.build(model, face, axis, lo, hi - lo, along.min(), along.max()))
        if bf is not None and bf.spread > BAND_SPREAD:
            try:
                return make_block(model, sampling, face, "band", bf, None, loops, lambda uv, ks: bf.to_xy(uv), made)
            except GeometryError:
                pass  # the affine frame below
    A = metric_frame(model, face, uv_all)
    return make_block(model, sampling, face, "uv", A, None, loops, lambda uv, ks: uv @ A.T, made)


def flat_block(model, sampling: EdgeSampling, face, loops) -> Block:
    """The face's 3D boundary projected on the plane across its mean normal."""
    loops = without_seams(model, loops)
    frame = plane_frame(wrap_occ(lambda: ob.face_mean_normal(model, face)))
    origin = sampling.xyz[sampling.node_ids(k for _, ks in loops for k in ks)].mean(axis=0)
    return make_block(
        model, sampling, face, "flat", origin, frame, loops,
        lambda uv, ks: (sampling.xyz[sampling.node_ids(ks)] - origin) @ frame[:2].T,
    )


def without_seams(model: ob.BRepModel, loops):
    """Drop the nodes of seam and degenerate edges from a face's loops (for flattening)."""
    out = []
    for uv, keys in loops:
        keep = [i for i, (ei, _) in enumerate(keys) if not (model.edges[ei].seam or model.edges[ei].degenerate)]
        if keep:
            out.append((uv[keep], [keys[i] for i in keep]))
    if not out:
        raise GeometryError("a face bounded only by seams and poles cannot be flattened (a full sphere?)")
    return out


def split_plan(model, sampling: EdgeSampling, face: int, split, base: int) -> FacePlan:
    """The band of :func:`split_at_poles` as a planar block (GeometryError where its loops are
    not simple) and each cap as a fan; the cut's nodes become virtual nodes from ``base`` on."""
    caps, band, cut_uv = split

    def renum(ks):
        return [("v", base + j) if ei == "v" else (ei, j) for ei, j in ks]

    block = uv_block(model, sampling, face, [(uv, renum(ks)) for uv, ks in band], made="pole split")
    fans = [FanCap(face, sampling.node_id(pk), sampling.node_ids(renum(ring)), ring_uv) for pk, ring, ring_uv in caps]
    return FacePlan([block], [], fans, list(ob.uv_to_xyz(model, face, cut_uv)))


def closed_plan(model, sampling: EdgeSampling, face: int, loops, size: float, base: int) -> FacePlan:
    """A closed face: a cubed sphere cast on it, unless that is poor (a long or non-star-shaped
    closed face): then fans at its poles and a band between."""
    tc = time.perf_counter()
    xyz, q, nrm = wrap_occ(lambda: closed_face_quads(model, face, size))[:3]
    sj = sj3(xyz, nrm, q)
    patch = Patch(face, xyz, q, nrm, sj, time.perf_counter() - tc)
    if sj.min() < AUTO_ACCEPT:
        split = wrap_occ(lambda: split_at_poles(model, face, loops, size))
        if split is not None:
            try:
                return split_plan(model, sampling, face, split, base)
            except GeometryError:
                pass
    return FacePlan(patches=[patch])


def polar_plan(model, sampling: EdgeSampling, face: int, loops, size: float, base: int) -> FacePlan | None:
    """The face in its polar frame, or None where it has none."""
    pf = PolarFrame.for_face(model, face, loops)
    if pf is None:
        return None
    to_xy = lambda uv, ks: pf.to_xy(uv)
    return FacePlan([make_block(model, sampling, face, "polar", pf, None, pf.without_pole(loops), to_xy)])


def pole_split_plan(model, sampling: EdgeSampling, face: int, loops, size: float, base: int) -> FacePlan | None:
    """Fans at the face's poles and the band between, or None where it cannot be cut so."""
    sp = split_at_poles(model, face, loops, size)
    return None if sp is None else split_plan(model, sampling, face, sp, base)


def whole_uv_plan(model, sampling: EdgeSampling, face: int, loops, size: float, base: int) -> FacePlan:
    """The face as one block in scaled UV (or its band frame)."""
    return FacePlan([uv_block(model, sampling, face, loops)])


def plan_face(model: ob.BRepModel, face: int, sampling: EdgeSampling, size: float, base: int) -> FacePlan:
    """One face into blocks in the best planar frame that has simple loops (see the module).

    Args:
        face: the face's index.
        sampling: the sampled edges (its ``params`` give the face's UV loops).
        size: the global target edge length.
        base: the index its virtual nodes start from (the virtual nodes of earlier faces).
    """
    f = model.faces[face]
    if not f.wires:  # an unbounded face (a damaged file's: its edges are gone)
        raise GeometryError(f"face {face} ({f.surface}) has no boundary")
    loops = ob.face_uv_loops(model, face, sampling.params)
    if is_closed_face(model, face):
        return closed_plan(model, sampling, face, loops, size, base)
    poles = any(model.edges[ei].degenerate for w in f.wires for ei, _ in w)
    first_error = None
    for attempt in (polar_plan, pole_split_plan) if poles else (whole_uv_plan,):
        try:
            plan = wrap_occ(lambda attempt=attempt: attempt(model, sampling, face, loops, size, base))
        except GeometryError as exc:  # its loops are not simple there: the next frame
            first_error = first_error or exc
            continue
        if plan is not None:
            return plan
    try:
        return FacePlan([flat_block(model, sampling, face, loops)])
    except GeometryError:
        raise first_error or GeometryError(f"face {face} ({f.surface}) has no planar frame to be meshed in") from None
