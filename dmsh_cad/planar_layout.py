"""The decompose and intervals stages for a 2D region whose boundary nodes are given.

The planar counterpart of :mod:`dmsh_cad.layout`, stage by stage:

1. **decompose** (:func:`cut_region`) — hole cuts (:func:`dmsh_cad.decompose.decompose`), then
   reflex splits of the blocks a submap cannot take; each simply connected block that a submap
   can take is typed (:func:`dmsh_cad.submap.corner_types`).
2. **curves** (:func:`region_curves`) — cut ends and typed corners are *breaks*; the boundary
   between breaks falls into *pieces*, and pieces and cuts are the curves. Each block's loops
   become traversals of curves.
3. **intervals** (:func:`count_problem`, :func:`dmsh_cad.intervals.assign_intervals`) — one
   integer program: every piece's count is *fixed* (its given segments: the boundary nodes are
   kept exactly), every cut's is free (at least :data:`dmsh_cad.layout.CUT_LOWER`, near its
   length over h); every block's total even, E = W and N = S for every typed block.
4. **cut sampling and meshing** (:func:`sub_regions`, :func:`mesh_decomposed`) — each cut is
   sampled once, evenly, its interior nodes shared by the blocks on both sides; the blocks are
   meshed together by the method registry (:func:`dmsh_cad.planar.run_methods_many`, the
   balanced blocks with their corner types) and stitched by node id.

Node numbering of the result: the given points first (unchanged, same order), then the cuts'
interior nodes (cut by cut, from its first end), then each block's interior nodes, block by
block. Nothing is merged by coordinates.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agents.geometry.loops import interior_angles
from agents.geometry.quality import scaled_jacobian

from .errors import GeometryError, MeshingError, OptionError
from .intervals import IntervalProblem, assign_intervals
from .layout import (
    CUT_LOWER,
    DECOMPOSE_NAMES,
    PIECE_UPPER,
    cut_block,
    hole_chooser_for,
    sides_match,
)
from .lift import KEEP_CUT_ABOVE
from .planar import run_methods, run_methods_many
from .submap import SHARP_TURN, eligible_types

__all__ = [
    "RegionCuts",
    "RegionCurves",
    "region_cuts",
    "cut_region",
    "region_curves",
    "count_problem",
    "sub_regions",
    "sampled_blocks",
    "mesh_sampled",
    "median_spacing",
    "mesh_decomposed",
]


@dataclass(frozen=True, eq=False)
class RegionCuts:
    """A region cut into blocks (decided on the given boundary nodes).

    Attributes:
        cuts: ``(a, b)`` boundary node ids of each cut.
        blocks: per block its loops (outer counter-clockwise, then holes clockwise) as node
            ids; a step ``a -> b`` between the two ends of a cut traverses that cut.
        made: per block ``"whole face"``, ``"hole cut"`` or ``"split"``.
        types: per block the submap type of each node of its outer loop, ``(k,)`` int64, or
            None where a submap cannot take the block (holes left, ineligible corners).
    """

    cuts: tuple[tuple[int, int], ...]
    blocks: tuple[tuple[np.ndarray, ...], ...]
    made: tuple[str, ...]
    types: tuple[np.ndarray | None, ...]


@dataclass(frozen=True, eq=False)
class RegionCurves:
    """The curves of a cut region and each block's loops as traversals of them.

    Curves ``0 .. P-1`` are the boundary pieces, ``P .. P+C-1`` the cuts (in the order of
    :attr:`RegionCuts.cuts`).

    Attributes:
        piece_segments: ``(P,)`` int64 number of given boundary segments of each piece.
        cut_length: ``(C,)`` float64 length of each cut.
        walks: per block, per loop, its traversals ``(curve, start node, forward)``; a piece is
            always traversed forward (the boundary keeps the region on its left), a cut from
            either end.
    """

    piece_segments: np.ndarray
    cut_length: np.ndarray
    walks: tuple[tuple[tuple[tuple[int, int, bool], ...], ...], ...]

    @property
    def n_pieces(self) -> int:
        return len(self.piece_segments)


def sharp_nodes(points: np.ndarray, loops: Sequence[np.ndarray]) -> np.ndarray:
    """``(n,)`` bool: the boundary nodes turning at least :data:`dmsh_cad.submap.SHARP_TURN`,
    the corners of a region given by its nodes (what CAD vertices are on a face)."""
    out = np.zeros(len(points), dtype=bool)
    for lp in loops:
        lp = np.asarray(lp)
        out[lp] = np.abs(np.pi - interior_angles(points[lp])) >= SHARP_TURN
    return out


def region_cuts(points: np.ndarray, cuts, blocks, kinds) -> RegionCuts:
    """A decomposition (:class:`dmsh_cad.decompose.Decomposition`'s cuts, blocks and kinds) as
    :class:`RegionCuts`: each simply connected block that a submap can take typed."""
    made = tuple("whole face" if k == "whole" else k for k in kinds)
    types = tuple(eligible_types(points, blk[0]) if len(blk) == 1 else None for blk in blocks)
    return RegionCuts(tuple(cuts), tuple(blocks), made, types)


def cut_region(
    points: np.ndarray, loops: Sequence[np.ndarray], h: float, hole_chooser=None
) -> RegionCuts:
    """Hole cuts, then reflex splits of the simply connected blocks a submap cannot take (a
    submapped grid handles reflex corners itself, and a split only adds irregular nodes
    there); the decomposition is :func:`dmsh_cad.decompose.decompose`'s, in units of ``h``.

    Args:
        points: ``(n, 2)`` float64 boundary nodes.
        loops: outer counter-clockwise, holes clockwise (:func:`dmsh_cad.planar.prepare_region`).
        h: the element length.
        hole_chooser: who chooses the hole cuts (:data:`dmsh_cad.decompose.HoleChooser`;
            None: the geometric chooser).
    """
    cuts, blocks, kinds = cut_block(points, loops, h, sharp_nodes(points, loops), hole_chooser)
    return region_cuts(points, cuts, blocks, kinds)


def region_curves(points: np.ndarray, loops: Sequence[np.ndarray], rc: RegionCuts) -> RegionCurves:
    """Breaks (cut ends, typed corners), the boundary pieces between them, and every block's
    loops as traversals of pieces and cuts.

    Raises:
        MeshingError: a block's loop steps between two nodes that are neither neighbours on
            the boundary nor the ends of a cut (a decomposition this module does not expect).
    """
    n = len(points)
    breaks = np.zeros(n, dtype=bool)
    for a, b in rc.cuts:
        breaks[[a, b]] = True
    for blk, t in zip(rc.blocks, rc.types):
        if t is not None:
            breaks[blk[0][t != 0]] = True
    # the piece of the boundary segment leaving each node, and the next node along the boundary
    piece_of = np.full(n, -1, dtype=np.int64)
    nxt = np.full(n, -1, dtype=np.int64)
    segments: list[int] = []
    for lp in loops:
        lp = np.asarray(lp, dtype=np.int64)
        nxt[lp] = np.roll(lp, -1)
        ks = np.flatnonzero(breaks[lp])
        start = int(ks[0]) if len(ks) else 0
        order = np.roll(lp, -start)
        first = len(segments)
        piece = np.cumsum(breaks[order]) - 1 if len(ks) else np.zeros(len(lp), dtype=np.int64)
        piece_of[order] = first + piece
        segments.extend(np.bincount(piece).tolist())
    cut_of = {}
    for c, (a, b) in enumerate(rc.cuts):
        cut_of[(a, b)] = (c, True)
        cut_of[(b, a)] = (c, False)
    P = len(segments)
    walks = []
    for blk in rc.blocks:
        walks.append(tuple(_walk(np.asarray(lp), breaks, piece_of, nxt, cut_of, P) for lp in blk))
    length = np.array([np.linalg.norm(points[a] - points[b]) for a, b in rc.cuts], dtype=np.float64)
    return RegionCurves(np.array(segments, dtype=np.int64), length.reshape(-1), tuple(walks))


def _walk(loop, breaks, piece_of, nxt, cut_of, P) -> tuple:
    """One block loop as traversals ``(curve, start node, forward)``, from a break or cut."""
    k = len(loop)
    steps = []
    for i in range(k):
        a, b = int(loop[i]), int(loop[(i + 1) % k])
        if (a, b) in cut_of:
            c, fwd = cut_of[(a, b)]
            steps.append((P + c, fwd))
        elif nxt[a] == b:
            steps.append((int(piece_of[a]), True))
        else:
            raise MeshingError(
                f"a block steps from node {a} to {b}: neither a boundary segment nor a cut"
            )
    # a curve starts at a break (every cut end is one); a loop without breaks is one piece
    starts = [i for i in range(k) if breaks[loop[i]]] or [0]
    return tuple((steps[i][0], int(loop[i]), steps[i][1]) for i in starts)


def _groups(walk, types: np.ndarray, loop: np.ndarray):
    """The two balance groups ``(E, W)`` and ``(N, S)`` of a typed block's outer loop walk."""
    pos = {int(v): i for i, v in enumerate(loop)}
    cum, dirs = 0, []
    for curve, start, _fwd in walk:
        cum += int(types[pos[start]])
        dirs.append((curve, cum % 4))
    return [
        (
            np.array([c for c, d in dirs if d == p], dtype=np.int64),
            np.array([c for c, d in dirs if d == m], dtype=np.int64),
        )
        for p, m in ((0, 2), (1, 3))
    ]


def count_problem(
    rc: RegionCuts, curves: RegionCurves, h: float
) -> tuple[IntervalProblem, np.ndarray]:
    """The integer program of the counts: pieces fixed, cuts free near ``length / h``, every
    block even, each typed block's opposite sides balanced (where they are within
    :data:`dmsh_cad.layout.BALANCE_RATIO`).

    Returns:
        The problem and ``(B,)`` bool, which blocks have balance groups in it.
    """
    P, C = curves.n_pieces, len(rc.cuts)
    w = curves.cut_length / h
    ideal = np.concatenate([curves.piece_segments.astype(np.float64), np.maximum(w, 1.0)])
    lower = np.concatenate([np.ones(P, dtype=np.int64), np.full(C, CUT_LOWER, dtype=np.int64)])
    upper = np.concatenate(
        [curves.piece_segments, np.maximum(np.ceil(PIECE_UPPER * w), 4).astype(np.int64)]
    )
    fixed = np.concatenate([curves.piece_segments, np.full(C, -1, dtype=np.int64)])
    blocks, balance, balance_block = [], [], []
    grouped = np.zeros(len(rc.blocks), dtype=bool)
    for b, (walk, t, blk) in enumerate(zip(curves.walks, rc.types, rc.blocks)):
        blocks.append(np.array([tr[0] for lp in walk for tr in lp], dtype=np.int64))
        if t is None:
            continue
        groups = _groups(walk[0], t, blk[0])
        if all(sides_match(ideal[a], ideal[m]) for a, m in groups):
            balance.extend(groups)
            balance_block.extend([b, b])
            grouped[b] = True
    problem = IntervalProblem(
        ideal=ideal,
        lower=lower,
        upper=upper,
        fixed=fixed,
        blocks=tuple(blocks),
        parity=np.ones(len(blocks), dtype=bool),
        balance=tuple(balance),
        balance_block=np.array(balance_block, dtype=np.int64),
    )
    return problem, grouped


def cut_points(points: np.ndarray, cuts, counts: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Each cut sampled evenly at its count: ``(xy (m, 2) of all the cuts' interior nodes,
    per cut the ids of its interior nodes from its first end)``, ids from ``len(points)`` on."""
    xy, ids, nxt = [], [], len(points)
    for (a, b), m in zip(cuts, counts):
        t = np.arange(1, int(m))[:, None] / int(m)
        xy.append(points[a] + t * (points[b] - points[a]))
        ids.append(np.arange(nxt, nxt + len(t), dtype=np.int64))
        nxt += len(t)
    return (np.concatenate(xy) if xy else np.zeros((0, 2))), ids


def sub_regions(rc: RegionCuts, xy: np.ndarray, cut_ids: list[np.ndarray], typed: np.ndarray):
    """Every block as a region for the method registry.

    Args:
        rc: the blocks.
        xy: ``(N, 2)`` the given points then the cuts' interior nodes.
        cut_ids: per cut the ids of its interior nodes (:func:`cut_points`).
        typed: ``(B,)`` bool, the blocks whose corner types go to the submap (balanced).

    Returns:
        ``(regions, types, ids)``: per block ``(points (k, 2), loops)`` in its own numbering,
        its types ``(k,)`` int64 or None, and ``ids (k,)`` int64 the global id of each point.
    """
    partner = {}
    for c, (a, b) in enumerate(rc.cuts):
        partner[(a, b)] = cut_ids[c]
        partner[(b, a)] = cut_ids[c][::-1]
    regions, types, ids = [], [], []
    for blk, t, ok in zip(rc.blocks, rc.types, typed):
        g, tt, local = [], [], []
        for li, lp in enumerate(blk):
            start = sum(len(x) for x in g)
            run = []
            for k in range(len(lp)):
                a, b = int(lp[k]), int(lp[(k + 1) % len(lp)])
                run.append(a)
                if li == 0 and t is not None:
                    tt.append(int(t[k]))
                inner = partner.get((a, b))
                if inner is not None:
                    run.extend(inner.tolist())
                    if li == 0 and t is not None:
                        tt.extend([0] * len(inner))
            g.append(np.array(run, dtype=np.int64))
            local.append(np.arange(start, start + len(run), dtype=np.int64))
        gid = np.concatenate(g)
        regions.append((xy[gid], local))
        types.append(np.array(tt, dtype=np.int64) if ok and t is not None else None)
        ids.append(gid)
    return regions, types, ids


def sampled_blocks(points: np.ndarray, loops: Sequence[np.ndarray], rc: RegionCuts, h: float):
    """The intervals stage and the cuts' sampling of a cut region: every cut's count from one
    integer program (:func:`count_problem`), each cut sampled once.

    Returns:
        ``(xy, regions, types, ids)``: ``(N, 2)`` float64 nodes (``points`` first, then the
        cuts' interior nodes), and per block as :func:`sub_regions` gives them (the balanced
        blocks with their corner types).

    Raises:
        MeshingError: the integer program has no solution, or a block's loop is not a walk of
            boundary segments and cuts.
    """
    curves = region_curves(points, loops, rc)
    problem, grouped = count_problem(rc, curves, h)
    sol = assign_intervals(problem)
    cxy, cut_ids = cut_points(points, rc.cuts, sol.counts[curves.n_pieces :])
    xy = np.concatenate([points, cxy])
    regions, types, ids = sub_regions(rc, xy, cut_ids, grouped & sol.balanced)
    return xy, regions, types, ids


def mesh_sampled(xy: np.ndarray, regions, types, ids, made, order: Sequence[str]):
    """Mesh the blocks of :func:`sampled_blocks` together by the method registry
    (:func:`dmsh_cad.planar.run_methods_many`) and stitch them by node id.

    Returns:
        ``(xy, quads, blocks_info)`` as :func:`mesh_decomposed` has them (``made`` per block).

    Raises:
        MeshingError: a block could not be meshed (every failed block named).
    """
    results = run_methods_many(regions, order, types)
    failed = [f"block {i}: {r}" for i, r in enumerate(results) if isinstance(r, MeshingError)]
    if failed:
        raise MeshingError("cut into blocks: " + "; ".join(failed))
    new_xy, quads, infos = _stitched(len(xy), ids, results)
    infos = [dict(info, made=m, quads=int(len(r[1]))) for info, m, r in zip(infos, made, results)]
    return np.concatenate([xy, new_xy]), quads, infos


def _stitched(
    n_base: int, ids: list[np.ndarray], results: list
) -> tuple[np.ndarray, np.ndarray, list]:
    """Blocks' meshes in one numbering: their interior nodes after ``n_base``, block by block."""
    new_xy, quads, nxt = [], [], n_base
    for gid, (p, q, _info) in zip(ids, results):
        nb = len(gid)
        to_global = np.concatenate([gid, np.arange(nxt, nxt + len(p) - nb, dtype=np.int64)])
        nxt += len(p) - nb
        new_xy.append(p[nb:])
        quads.append(to_global[q])
    return np.concatenate(new_xy), np.concatenate(quads), [r[2] for r in results]


def median_spacing(points: np.ndarray, loops: Sequence[np.ndarray]) -> float:
    """The element length h of a region given by its nodes: its median boundary segment."""
    seg = [np.linalg.norm(points[np.roll(lp, -1)] - points[lp], axis=1) for lp in loops]
    return float(np.median(np.concatenate(seg)))


def _whole(points, loops, order, why: str | None):
    xy, quads, info = run_methods(points, loops, order)
    info = dict(info, made="whole face", quads=int(len(quads)))
    if why:
        info["tried"] = [*info.get("tried", []), why]
    return xy, quads, [info]


def mesh_decomposed(
    points: np.ndarray,
    loops: Sequence[np.ndarray],
    order: Sequence[str],
    *,
    decompose: str = "auto",
    hole_chooser=None,
) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Mesh a region cut into blocks, its given boundary nodes kept exactly (see the module).

    Args:
        points: ``(n, 2)`` float64 boundary nodes, ``loops`` index them (outer counter-clockwise,
            holes clockwise, an even total), as :func:`dmsh_cad.planar.prepare_region` returns.
        order: the methods to try per block (:func:`dmsh_cad.planar.run_methods_many`).
        decompose: ``"geometric"`` keeps the cut mesh unless a block fails; ``"auto"`` also
            meshes the region whole where the cut mesh's minimum scaled Jacobian is under
            :data:`dmsh_cad.lift.KEEP_CUT_ABOVE`, and keeps the better minimum; ``"agent"``
            is ``"geometric"`` with the holes cut by ``hole_chooser``; ``"none"`` meshes it
            whole.
        hole_chooser: who chooses the hole cuts (:data:`dmsh_cad.decompose.HoleChooser`; None:
            the geometric chooser). The caller loads the agent's for ``"agent"``
            (:func:`dmsh_cad.layout.hole_chooser_for`).

    Returns:
        ``(xy, quads, blocks_info)``: ``(N, 2)`` float64 nodes (``points`` first, unchanged,
        then the cuts' interior nodes, then each block's interior nodes), ``(M, 4)`` int64
        counter-clockwise quads, and per block the method's info dict with ``"made"`` and
        ``"quads"``.

    Raises:
        OptionError: unknown ``decompose``.
        MeshingError: the region could not be meshed whole either.
        DependencyMissing: ``"agent"`` without ``hole_chooser`` and no hole agent's weights.
    """
    if decompose not in DECOMPOSE_NAMES:
        raise OptionError(f"unknown decompose {decompose!r}: use {', '.join(DECOMPOSE_NAMES)}")
    points = np.asarray(points, dtype=np.float64)
    if decompose == "none":
        return _whole(points, loops, order, None)
    if decompose == "agent" and hole_chooser is None:
        hole_chooser = hole_chooser_for(decompose)
    h = median_spacing(points, loops)
    try:
        rc = cut_region(points, loops, h, hole_chooser)
    except GeometryError as exc:
        return _whole(points, loops, order, f"decompose: {exc}")
    if not rc.cuts:
        return _whole(points, loops, order, None)
    try:
        xy, regions, types, ids = sampled_blocks(points, loops, rc, h)
    except MeshingError as exc:
        return _whole(points, loops, order, f"intervals: {exc}")
    try:
        out_xy, quads, infos = mesh_sampled(xy, regions, types, ids, rc.made, order)
    except MeshingError as exc:
        return _whole(points, loops, order, str(exc))
    sj = scaled_jacobian(out_xy, quads)
    cut = (float(sj.min()), float(sj.mean()))
    if decompose == "auto" and cut[0] < KEEP_CUT_ABOVE:
        try:
            whole = _whole(
                points, loops, order, f"cut into {len(infos)} blocks: minimum {cut[0]:.3f}"
            )
        except MeshingError:
            whole = None
        # the better minimum; on a tie (the same worst quad, at a sharp corner of the boundary
        # that no cut changes) the better mean
        if whole is not None and (whole[2][0]["min_quality"], whole[2][0]["mean_quality"]) > cut:
            return whole
    return out_xy, quads, infos
