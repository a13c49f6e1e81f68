"""The planar pipeline: ``mesh_polygon`` and the registry of region meshers.

A region mesher takes boundary nodes and loops (outer counter-clockwise, holes clockwise, even
node total) and returns ``(points, quads)`` with the boundary nodes first and unchanged.
``"mapped"`` is a transfinite grid for matching four-sided patches, ``"agent"`` the trained
P-SAC mesher (``agents/weights/mesher.pt``) on simply connected regions, ``"expert"`` the
rule-based advancing front, ``"fallback"`` the always-last partition-and-template mesher.
``"auto"`` tries :data:`AUTO_ORDER` per block (see :func:`run_methods_many` for which result it
keeps).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Literal, get_args

import numpy as np
import shapely

from agents.geometry.loops import edge_lengths, loop_defects, resample_loop, signed_area

from .errors import GeometryError, MeshingError, OptionError
from .fallback import mesh_region
from .limits import MAX_QUADS, check_max_quads, check_quads
from .mesh import QuadMesh

__all__ = ["mesh_polygon", "prepare_region", "run_methods", "run_methods_many", "Method", "METHODS"]

Method = Literal["auto", "mapped", "submap", "agent", "expert", "fallback"]
#: every method name a user may pass
METHOD_NAMES: tuple[str, ...] = get_args(Method)
RegionMesher = Callable[[np.ndarray, Sequence[np.ndarray]], tuple[np.ndarray, np.ndarray]]

def mesh_region_expert(points: np.ndarray, loops: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The rule-based expert playing the meshing environment on one simply connected region."""
    from agents.envs.mesh_env import MeshEnv
    from agents.mesher.expert import solve

    if len(loops) != 1:
        raise MeshingError("the expert meshes simply connected regions (holes need the hole agent)")
    loop = np.asarray(loops[0])
    env = MeshEnv()
    finished, steps, _ = solve(env, {"loops": [points[loop]]})
    if not finished:
        raise MeshingError(f"the expert did not finish ({steps} steps, {len(env.front)} front nodes left)")
    P, Q = env.mesh()
    return smooth_env_mesh(points, loop, P, Q, "expert")


def smooth_env_mesh(points, loop, P, Q, name):
    """An environment's finished mesh ``(P, Q)`` (its first ``len(loop)`` nodes are
    ``points[loop]``) in the region's numbering (``points`` first, unchanged), smoothed with
    the boundary fixed; MeshingError (naming ``name``) where a quad is inverted after that."""
    from agents.geometry.quality import scaled_jacobian
    from agents.geometry.smoothing import smooth

    n = len(loop)
    # env node k < n is loop[k]; the rest are new
    ids = np.concatenate([loop, np.arange(len(points), len(points) + len(P) - n)])
    out = np.concatenate([points, P[n:]])
    quads = ids[Q]
    fixed = np.zeros(len(out), dtype=bool)
    fixed[: len(points)] = True
    out = smooth(out, quads, fixed)
    if scaled_jacobian(out, quads).min() <= 0:
        raise MeshingError(f"the {name}'s mesh has inverted quads after smoothing")
    return out, quads


def mesh_regions_agent(regions: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]]) -> list:
    """The shipped P-SAC meshing agent on many simply connected regions at once: one forward
    pass serves one step of every episode still running (deterministic first, then two sampled
    retries for the ones not finished), then the same smoothing as the expert's. Returns per
    region ``(points, quads)`` or the :class:`MeshingError` that says why not."""
    from agents.mesher.policy import default_policy, mesh_loops

    out: list = [None] * len(regions)
    policy = default_policy()
    todo = []
    for i, (_points, loops) in enumerate(regions):
        if len(loops) != 1:
            out[i] = MeshingError("the agent meshes simply connected regions (holes need the hole agent)")
        elif len(loops[0]) < 4:
            out[i] = MeshingError(f"the agent needs at least 4 boundary nodes, got {len(loops[0])}")
        elif policy is None:
            out[i] = MeshingError("no trained mesher weights are shipped (agents/weights/mesher.pt)")
        else:
            todo.append(i)
    if not todo:
        return out
    loops_xy = [regions[i][0][np.asarray(regions[i][1][0])] for i in todo]
    for i, (P, Q, res) in zip(todo, mesh_loops(loops_xy, policy)):
        points, loops = regions[i]
        if not res["finished"]:
            out[i] = MeshingError(f"the agent did not finish ({res['steps']} steps, {res['attempts']} attempts)")
            continue
        try:
            out[i] = smooth_env_mesh(points, np.asarray(loops[0]), P, Q, "agent")
        except MeshingError as exc:
            out[i] = exc
    return out


def mesh_region_agent(points: np.ndarray, loops: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The shipped P-SAC meshing agent on one simply connected region (see
    :func:`mesh_regions_agent`)."""
    (r,) = mesh_regions_agent([(points, loops)])
    if isinstance(r, MeshingError):
        raise r
    return r


def mesh_region_mapped(points: np.ndarray, loops: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A structured grid: transfinite for a single loop of four corners whose opposite sides
    have equal node counts (box faces, cylinder sides, thread strips), as Gmsh's transfinite
    meshing gives it; an O-grid for a single smooth loop without corners (hole bottoms, caps,
    slots; :func:`dmsh_cad.templates.ogrid`)."""
    from .fallback import mapped_grid
    from .templates import ogrid

    if len(loops) == 1:
        loop = np.asarray(loops[0])
        if (out := mapped_grid(points, loop)) is not None or (out := ogrid(points, loop)) is not None:
            return out
    raise MeshingError("not a four-sided patch with matching opposite sides, nor a smooth loop for an O-grid")


def mesh_region_submap(points: np.ndarray, loops: Sequence[np.ndarray], types: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A submapped grid (:mod:`dmsh_cad.submap`): every interior node of valence 4, on a
    simply connected block whose corners (``types`` per point, as the interval assignment
    balanced them; else classified here) close a rectilinear logical polygon."""
    from . import submap as sm

    if types is None:
        return sm.mesh_region_submap(points, loops)
    if len(loops) != 1:
        raise MeshingError("submapping meshes simply connected regions")
    loop = np.asarray(loops[0])
    try:
        return sm.submap(points, loop, np.asarray(types)[loop])
    except GeometryError as exc:
        raise MeshingError(f"submap: {exc}") from None


#: method name -> region mesher
METHODS: dict[str, RegionMesher] = {
    "mapped": mesh_region_mapped,
    "submap": mesh_region_submap,
    "agent": mesh_region_agent,
    "expert": mesh_region_expert,
    "fallback": mesh_region,
}
#: what "auto" tries, in order: a structured grid where the block is a matching four-sided
#: patch, the agent, the fallback. The expert is left out: it is slower than the agent and
#: below it in quality on the held-out domains.
AUTO_ORDER: tuple[str, ...] = ("mapped", "submap", "agent", "fallback")
#: "auto" keeps a block's result when its minimum scaled Jacobian reaches this; otherwise it
#: tries the next method and keeps the best minimum
AUTO_ACCEPT = 0.3
#: "auto" gives the agent blocks of at most this many boundary nodes: an advancing front costs
#: a step per quad, each step linear in the front, while the fallback's cost grows slowly;
#: larger blocks are the block-decomposition agent's job (not shipped yet), so they go to the
#: fallback. 160 before 2026-12-22: on the blocks of six corpus parts (bracket, ctc01, ctc03,
#: ctc05, ftc10, featuretype) the agent failed 23 of its 35 blocks of 101-160 nodes (after
#: three attempts each) and beat the fallback on 5; with 100 the main stage of
#: trimesh_featuretype takes half the CPU time and gives the same mesh
AUTO_AGENT_MAX_NODES = 100
#: methods after which "auto" still runs the next ones and keeps the better mesh (by minimum
#: scaled Jacobian reaching AUTO_ACCEPT, then min + mean): the agent's mean is often higher
#: than the fallback's, its minimum sometimes lower, and the fallback is cheap
AUTO_COMPARE = ("agent",)
#: the best meshes of these methods get a last node optimisation over every free node (not only
#: the worst ones, as their own smoothing does): the compass search of
#: :func:`agents.geometry.smoothing.optimize_nodes` for each node's quads (their minimum plus a
#: fifth of their mean), kept where the block's minimum does not fall (in its frame here, on the
#: surface in :func:`dmsh_cad.lift.lift_blocks`). Measured 2026-12-22 at the default size
#: (``benchmarks/surface.py``, scaled Jacobian on the surface), none -> two sweeps:
#: trimesh_featuretype mean 0.941 -> 0.946, minimum 0.305 -> 0.315, the polish 7% of the CPU
#: time; nist_ctc01 mean 0.936 -> 0.942 (9%); the bracket sample's minimum 0.609 -> 0.648
#: (one sweep: featuretype 0.943, half the time)
#: the methods whose best meshes get cavity remeshing (:mod:`dmsh_cad.regularize`) before the
#: polish: mapped and submapped meshes have no irregular node inside
REGULARIZE_METHODS: tuple[str, ...] = ("fallback", "agent", "expert")
POLISH_METHODS = ("fallback", "agent", "expert", "submap", "mapped")
#: sweeps of that optimisation (0: none)
POLISH_SWEEPS = 2
#: the polish visits the free nodes of the quads below this scaled Jacobian (each sweep anew)
POLISH_BELOW = np.inf



def run_methods(points, loops, order: Sequence[str]):
    """Mesh one block with the first method of ``order`` that succeeds well enough (see
    :func:`run_methods_many`). Returns ``(xy, quads, block_info)``; MeshingError otherwise."""
    (r,) = run_methods_many([(points, loops)], order)
    if isinstance(r, MeshingError):
        raise r
    return r


def run_methods_many(
    regions: Sequence[tuple[np.ndarray, Sequence[np.ndarray]]],
    order: Sequence[str],
    types: Sequence[np.ndarray | None] | None = None,
    keep_unpolished: bool = False,
) -> list:
    """Mesh many blocks, method by method of ``order``; the agent plays all its blocks in one
    batch.

    With one method, its result or its MeshingError. With several ("auto"), a result whose
    minimum scaled Jacobian is below :data:`AUTO_ACCEPT`, or that comes from a method of
    :data:`AUTO_COMPARE`, is kept aside while the next method runs, and the best wins (a minimum
    reaching AUTO_ACCEPT first, then the larger min + mean); "auto" gives the agent blocks of at
    most :data:`AUTO_AGENT_MAX_NODES` boundary nodes. The best meshes of the methods of
    :data:`REGULARIZE_METHODS` are remeshed in cavities round their irregular nodes
    (:func:`dmsh_cad.regularize.regularize`; ``block["regularized"]``: the irregular nodes it
    removed, ``block["regularize_seconds"]``), and those of :data:`POLISH_METHODS` then
    polished (:func:`polish`); with ``keep_unpolished`` the block info
    of each mesh the polish moved holds its points and quality before (``"unpolished"``:
    ``(xy, min, mean)``), for the lift to judge the two on the surface. Returns per block
    ``(xy, quads, block_info)`` or a MeshingError."""
    from agents.geometry.quality import scaled_jacobian

    errors: list[list[str]] = [[] for _ in regions]
    best: list = [None] * len(regions)
    done = [False] * len(regions)
    for name in order:
        todo = []
        for i, (points, _) in enumerate(regions):
            if done[i]:
                continue
            if name == "agent" and len(order) > 1 and len(points) > AUTO_AGENT_MAX_NODES:
                errors[i].append(f"agent: {len(points)} boundary nodes, above {AUTO_AGENT_MAX_NODES} for auto")
                continue
            todo.append(i)
        if not todo:
            continue
        t = time.perf_counter()
        if name == "agent":
            outs = mesh_regions_agent([regions[i] for i in todo])
            each = (time.perf_counter() - t) / len(todo)  # the batch's time, shared out
            timed = [(r, each) for r in outs]
        else:
            timed = []
            for i in todo:
                t1 = time.perf_counter()
                try:
                    extra = {"types": types[i]} if name == "submap" and types is not None else {}
                    r = _run(name, *regions[i], **extra)
                except MeshingError as exc:
                    r = exc
                timed.append((r, time.perf_counter() - t1))
        for i, (r, sec) in zip(todo, timed):
            if isinstance(r, MeshingError):
                errors[i].append(f"{name}: {r}")
                continue
            xy, quads = r
            sj = scaled_jacobian(xy, quads) if len(quads) else np.zeros(1)
            q, qm = float(sj.min()), float(sj.mean())
            block = {
                "method": name,
                "steps": int(len(quads)),
                "seconds": sec,
                "boundary_nodes": int(len(regions[i][0])),
                "min_quality": q,
                "mean_quality": qm,
            }
            if errors[i]:
                block["tried"] = list(errors[i])
            if best[i] is None or _rank(block) > _rank(best[i][2]):
                best[i] = (xy, quads, block)
            if len(order) == 1 or (q >= AUTO_ACCEPT and name not in AUTO_COMPARE):
                done[i] = True
            elif q < AUTO_ACCEPT:
                errors[i].append(f"{name}: minimum quality {q:.3f} below {AUTO_ACCEPT}")
            else:
                errors[i].append(f"{name}: min {q:.3f}, mean {qm:.3f}, compared with the next method")
    for i, b in enumerate(best):
        if b is not None and b[2]["method"] in REGULARIZE_METHODS:
            best[i] = _regularized(b, regions[i][1])
    which = [i for i, b in enumerate(best) if b is not None and b[2]["method"] in POLISH_METHODS]
    for i, b in zip(which, polish([best[i] for i in which], [len(regions[i][0]) for i in which])):
        if keep_unpolished and b[0] is not best[i][0]:
            was = best[i][2]
            b = (b[0], b[1], dict(b[2], unpolished=(best[i][0], was["min_quality"], was["mean_quality"])))
        best[i] = b
    return [b if b is not None else MeshingError("; ".join(e)) for b, e in zip(best, errors)]


def _regularized(b: tuple, loops) -> tuple:
    """One block's ``(xy, quads, info)`` after cavity remeshing
    (:func:`dmsh_cad.regularize.regularize`), with ``info["regularized"]`` the irregular nodes
    it removed and its quality entries updated where it changed the mesh."""
    from agents.geometry.quality import scaled_jacobian

    from .regularize import regularize

    xy, quads, info = b
    t = time.perf_counter()
    P, Q, removed = regularize(xy, quads, loops)
    info = dict(info, regularized=int(removed), regularize_seconds=time.perf_counter() - t)
    if not removed:
        return xy, quads, info
    sj = scaled_jacobian(P, Q)
    info.update(steps=int(len(Q)), min_quality=float(sj.min()), mean_quality=float(sj.mean()))
    return P, Q, info


def polish(meshes: Sequence[tuple], n_fixed: Sequence[int], sweeps: int | None = None) -> list[tuple]:
    """Each ``(xy, quads, block)`` after :data:`POLISH_SWEEPS` sweeps of the node optimisation
    over every free node (each mesh's first ``n_fixed`` nodes stay), or as given where that
    would lower its minimum scaled Jacobian; ``block``'s quality entries follow, and
    ``block["polish_seconds"]`` is its share (by quads) of the time.

    The meshes are optimised in one call, side by side (their nodes apart, so one vectorised
    search serves all: small blocks one by one cost ten times as much), and each comes out as
    it would alone, bit for bit (:func:`agents.geometry.smoothing.column_sum`): the result does
    not depend on which blocks a worker was given.
    """
    from agents.geometry.quality import scaled_jacobian
    from agents.geometry.smoothing import optimize_nodes

    sweeps = POLISH_SWEEPS if sweeps is None else sweeps
    if sweeps <= 0 or not meshes:
        return list(meshes)
    t = time.perf_counter()
    starts = np.cumsum([0] + [len(xy) for xy, _, _ in meshes])
    fixed = np.zeros(starts[-1], dtype=bool)
    for s, nf in zip(starts, n_fixed):
        fixed[s : s + nf] = True
    xy_all = np.concatenate([xy for xy, _, _ in meshes]).astype(float)
    quads_all = np.concatenate([q + s for (_, q, _), s in zip(meshes, starts)]).astype(np.int64)
    moved = optimize_nodes(xy_all, quads_all, fixed, sweeps=sweeps, below=POLISH_BELOW)
    share = (time.perf_counter() - t) / max(len(quads_all), 1)
    out = []
    for (xy, quads, block), s in zip(meshes, starts):
        new = moved[s : s + len(xy)]
        block = dict(block, polish_seconds=share * len(quads))
        sj = scaled_jacobian(new, quads) if len(quads) else None
        if sj is None or float(sj.min()) < block["min_quality"]:
            out.append((xy, quads, block))
        else:
            out.append((new, quads, dict(block, min_quality=float(sj.min()), mean_quality=float(sj.mean()))))
    return out


def _rank(block: dict) -> tuple:
    return (block["min_quality"] >= AUTO_ACCEPT, block["min_quality"] + block["mean_quality"])


def as_loop(obj, name: str) -> np.ndarray:
    """``obj`` as an ``(n, 2)`` float64 loop, a closing repeat of the first point dropped;
    GeometryError (naming ``name``) for anything else."""
    try:
        a = np.asarray(obj, dtype=np.float64)
    except (TypeError, ValueError):
        raise GeometryError(f"{name}: expected a sequence of (x, y) points") from None
    if a.ndim != 2 or a.shape[1] != 2:
        raise GeometryError(f"{name}: expected an (n, 2) array of points, got shape {a.shape}")
    if len(a) > 1 and np.array_equal(a[0], a[-1]):
        a = a[:-1]  # a closing repeat of the first point is not a node
    return a


def prepare_region(
    outer, holes: Sequence = (), size: float | None = None
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Check and normalise a region: ``(points, loops)`` ready for a region mesher.

    ``points`` holds the outer loop's nodes then each hole's, in the order given (resampled
    first when ``size`` is set); ``loops`` index them with the outer loop counter-clockwise and
    the holes clockwise.

    Raises:
        GeometryError: a degenerate or self-intersecting loop, holes outside the outer loop or
            overlapping, or (with ``size=None``) an odd node total.
    """
    loops_xy = [as_loop(outer, "outer")] + [as_loop(h, f"hole {i}") for i, h in enumerate(holes)]
    if size is not None:
        if not (np.isfinite(size) and size > 0):
            raise OptionError(f"size must be a positive number, got {size!r}")
        for i, lp in enumerate(loops_xy):
            name = "outer" if i == 0 else f"hole {i - 1}"
            if d := loop_defects(lp):
                raise GeometryError(f"{name}: {d[0]}")
        loops_xy = [resample_loop(lp, float(size)) for lp in loops_xy]
        if sum(len(lp) for lp in loops_xy) % 2:
            # one more node, in the middle of the longest edge, fixes parity
            k = int(np.argmax([edge_lengths(lp).max() for lp in loops_xy]))
            lp = loops_xy[k]
            j = int(np.argmax(edge_lengths(lp)))
            mid = 0.5 * (lp[j] + lp[(j + 1) % len(lp)])
            loops_xy[k] = np.insert(lp, j + 1, mid, axis=0)
    for i, lp in enumerate(loops_xy):
        name = "outer" if i == 0 else f"hole {i - 1}"
        if d := loop_defects(lp):
            raise GeometryError(f"{name}: {d[0]}")
    total = sum(len(lp) for lp in loops_xy)
    if total % 2:
        raise GeometryError(
            f"the boundary has {total} nodes, an odd number: an all-quad mesh needs an even "
            "total (add or remove one node, or pass size= to resample)"
        )
    outer_poly = shapely.Polygon(loops_xy[0])
    hole_polys = [shapely.Polygon(h) for h in loops_xy[1:]]
    for i, hp in enumerate(hole_polys):
        if not outer_poly.contains(hp):
            raise GeometryError(f"hole {i} is not strictly inside the outer loop")
        for j in range(i):
            if hp.intersects(hole_polys[j]):
                raise GeometryError(f"hole {i} touches or overlaps hole {j}")
    points = np.concatenate(loops_xy)
    loops, start = [], 0
    for i, lp in enumerate(loops_xy):
        idx = np.arange(start, start + len(lp))
        start += len(lp)
        want_ccw = i == 0
        if (signed_area(lp) > 0) != want_ccw:
            idx = idx[::-1].copy()
        loops.append(idx)
    return points, loops


def _run(name: str, points, loops, **extra):
    try:
        fn = METHODS[name]
    except KeyError:
        raise MeshingError(
            f"method {name!r} is not available in this build (available: {', '.join(METHODS)})"
        ) from None
    return fn(points, loops, **extra)


def _quads_at(outer, holes, spacing: float) -> int:
    """About how many quads of edge ``spacing`` cover the region (its area over spacing^2); 0
    for input that is not loops of points (:func:`prepare_region` says what is wrong)."""
    try:
        area = abs(signed_area(np.asarray(outer, dtype=float))) - sum(abs(signed_area(np.asarray(h, dtype=float))) for h in holes)
    except (TypeError, ValueError, IndexError):
        return 0
    return int(round(max(area, 0.0) / spacing**2))


def mesh_polygon(
    outer,
    holes: Sequence = (),
    size: float | None = None,
    *,
    method: Method = "auto",
    seed: int = 0,
    decompose: str = "auto",
    max_quads: int | None = MAX_QUADS,
) -> QuadMesh:
    """All-quad mesh of a planar region.

    Args:
        outer: ``(n, 2)`` points of the outer loop (either orientation; a closing repeat of the
            first point is ignored).
        holes: loops of the holes, each ``(k, 2)``.
        size: None keeps the given points as the boundary nodes, exactly; a number resamples
            every edge to about that length (corners kept) and fixes the parity.
        method: ``"auto"`` (per block: a mapped grid where it applies, the shipped agent, the
            fallback; see :data:`AUTO_ORDER` and :data:`AUTO_ACCEPT`), or one of ``"mapped"``,
            ``"agent"``, ``"expert"``, ``"fallback"`` alone.
        seed: seed for any randomness of the methods (the fallback is deterministic).
        decompose: with ``method="auto"``, ``"auto"`` or ``"geometric"`` cut the region into
            blocks first (hole cuts, reflex splits where a submap cannot take a block), the
            given boundary nodes kept, the cuts' counts chosen by one integer program
            (:func:`dmsh_cad.planar_layout.mesh_decomposed`; "auto" keeps the region whole
            where that is better); ``"agent"`` is "geometric" with the holes cut by the hole
            agent (the weights of ``$DMSH_HOLE_WEIGHTS``, else ``agents/weights/hole.pt``;
            ``info["hole_agent"]`` says how many holes it cut and how many fell back to the
            geometric chooser); ``"none"`` meshes the region as one block. A single named
            method always meshes it as one block.
        max_quads: refuse a region that would get more than about this many quads (its area
            over the square of the size, or of the given boundary's mean spacing), before it
            is resampled or meshed (None: no limit).

    Returns:
        A :class:`QuadMesh` whose first nodes are the boundary nodes (outer loop then holes, in
        the order given), ``z = 0``; ``info["blocks"]`` reports the method of each block.

    Raises:
        GeometryError: the region is invalid (see :func:`prepare_region`).
        MeshingError: the method asked for could not mesh the region.
        OptionError: unknown method or decompose, bad size, or more than ``max_quads``.
        DependencyMissing: ``decompose="agent"`` without the hole agent's weights.
    """
    from .layout import DECOMPOSE_NAMES, hole_chooser_for  # scipy: loaded on first use

    if method not in METHOD_NAMES:
        raise OptionError(f"unknown method {method!r}: use {', '.join(METHOD_NAMES)}")
    if decompose not in DECOMPOSE_NAMES:
        raise OptionError(f"unknown decompose {decompose!r}: use {', '.join(DECOMPOSE_NAMES)}")
    check_max_quads(max_quads)
    t0 = time.perf_counter()
    chooser = hole_chooser_for(decompose)  # missing weights: refused before any work
    if size is not None and np.isfinite(size) and size > 0:  # before resampling: it could be huge
        check_quads(_quads_at(outer, holes, float(size)), max_quads)
    points, loops = prepare_region(outer, holes, size)
    if size is None:
        spacing = sum(float(np.linalg.norm(np.roll(points[lp], -1, 0) - points[lp], axis=1).sum()) for lp in loops) / len(points)
        check_quads(_quads_at(points[loops[0]], [points[h] for h in loops[1:]], spacing), max_quads)
    order = [m for m in AUTO_ORDER if m in METHODS] if method == "auto" else [method]
    if method == "auto" and decompose != "none":
        from .planar_layout import mesh_decomposed

        xy, quads, blocks = mesh_decomposed(points, loops, order, decompose=decompose, hole_chooser=chooser)
    else:
        xy, quads, block = run_methods(points, loops, order)
        blocks = [block]
    info = {"blocks": blocks, "seconds": time.perf_counter() - t0, "seed": seed}
    if chooser is not None:  # the cuts are all kept, or the region meshed whole
        info["hole_agent"] = chooser.info(None if any(b.get("made") not in (None, "whole face") for b in blocks) else [])
    return QuadMesh(xy, quads, info=info)
