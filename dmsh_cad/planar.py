"""The planar pipeline: ``mesh_polygon`` and the registry of region meshers.

A region mesher takes boundary nodes and loops (outer counter-clockwise, holes clockwise, even
node total) and returns ``(points, quads)`` with the boundary nodes first and unchanged.
``"agent"`` is the trained P-SAC mesher (``agents/weights/mesher.pt``) on simply connected
regions, ``"expert"`` the rule-based advancing front, ``"fallback"`` the always-last
partition-and-template mesher. ``"auto"`` tries :data:`AUTO_ORDER` per block and keeps the first
result whose minimum scaled Jacobian reaches :data:`AUTO_ACCEPT` (else the best one found).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Literal

import numpy as np
import shapely

from agents.geometry.loops import edge_lengths, loop_defects, resample_loop, signed_area

from .errors import GeometryError, MeshingError, OptionError
from .fallback import mesh_region
from .mesh import QuadMesh

__all__ = ["mesh_polygon", "prepare_region", "Method", "METHODS"]

Method = Literal["auto", "mapped", "agent", "expert", "fallback"]
#: every method name a user may pass
METHOD_NAMES = ("auto", "mapped", "agent", "expert", "fallback")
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
    return _smooth_env_mesh(points, loop, P, Q, "expert")


def _smooth_env_mesh(points, loop, P, Q, name):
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


def mesh_region_agent(points: np.ndarray, loops: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The shipped P-SAC meshing agent on one simply connected region (deterministic first, then
    two sampled retries), followed by the same smoothing as the expert's."""
    from agents.mesher.policy import default_policy, mesh_loops

    if len(loops) != 1:
        raise MeshingError("the agent meshes simply connected regions (holes need the hole agent)")
    policy = default_policy()
    if policy is None:
        raise MeshingError("no trained mesher weights are shipped (agents/weights/mesher.pt)")
    loop = np.asarray(loops[0])
    ((P, Q, res),) = mesh_loops([points[loop]], policy)
    if not res["finished"]:
        raise MeshingError(f"the agent did not finish ({res['steps']} steps, {res['attempts']} attempts)")
    return _smooth_env_mesh(points, loop, P, Q, "agent")


def mesh_region_mapped(points: np.ndarray, loops: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A transfinite grid, for a single loop of four corners whose opposite sides have equal node
    counts (box faces, cylinder sides, thread strips): the structured answer, as Gmsh's
    transfinite meshing gives it."""
    from .fallback import _mapped

    if len(loops) != 1 or (out := _mapped(points, np.asarray(loops[0]))) is None:
        raise MeshingError("not a four-sided patch with matching opposite sides")
    return out


#: method name -> region mesher
METHODS: dict[str, RegionMesher] = {
    "mapped": mesh_region_mapped,
    "agent": mesh_region_agent,
    "expert": mesh_region_expert,
    "fallback": mesh_region,
}
#: what "auto" tries, in order: a structured grid where the block is a matching four-sided
#: patch, the agent, the fallback. The expert is left out: it is slower than the agent and
#: below it in quality on the held-out domains.
AUTO_ORDER: tuple[str, ...] = ("mapped", "agent", "fallback")
#: "auto" keeps a block's result when its minimum scaled Jacobian reaches this; otherwise it
#: tries the next method and keeps the best minimum
AUTO_ACCEPT = 0.3
#: "auto" gives the agent blocks of at most this many boundary nodes: an advancing front costs
#: a step per quad, each step linear in the front, while the fallback's cost grows slowly;
#: larger blocks are the block-decomposition agent's job (not shipped yet), so they go to the
#: fallback
AUTO_AGENT_MAX_NODES = 160


def run_methods(points, loops, order: Sequence[str]):
    """Mesh one block with the first method of ``order`` that succeeds well enough.

    With one method, its result or its MeshingError. With several ("auto"), a result whose
    minimum scaled Jacobian is below :data:`AUTO_ACCEPT` is kept aside while the next method
    runs, and the best minimum wins. Returns ``(xy, quads, block_info)``."""
    from agents.geometry.quality import scaled_jacobian

    errors, best = [], None
    for name in order:
        if name == "agent" and len(order) > 1 and len(points) > AUTO_AGENT_MAX_NODES:
            errors.append(f"agent: {len(points)} boundary nodes, above {AUTO_AGENT_MAX_NODES} for auto")
            continue
        t = time.perf_counter()
        try:
            xy, quads = _run(name, points, loops)
        except MeshingError as exc:
            errors.append(f"{name}: {exc}")
            continue
        q = float(scaled_jacobian(xy, quads).min()) if len(quads) else 0.0
        block = {
            "method": name,
            "steps": int(len(quads)),
            "seconds": time.perf_counter() - t,
            "boundary_nodes": int(len(points)),
            "min_quality": q,
        }
        if errors:
            block["tried"] = list(errors)
        if best is None or q > best[2]["min_quality"]:
            best = (xy, quads, block)
        if q >= AUTO_ACCEPT or len(order) == 1:
            break
        errors.append(f"{name}: minimum quality {q:.3f} below {AUTO_ACCEPT}")
    if best is None:
        raise MeshingError("; ".join(errors))
    return best


def _as_loop(obj, name: str) -> np.ndarray:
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
    loops_xy = [_as_loop(outer, "outer")] + [_as_loop(h, f"hole {i}") for i, h in enumerate(holes)]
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


def _run(name: str, points, loops):
    try:
        fn = METHODS[name]
    except KeyError:
        raise MeshingError(
            f"method {name!r} is not available in this build (available: {', '.join(METHODS)})"
        ) from None
    return fn(points, loops)


def mesh_polygon(
    outer,
    holes: Sequence = (),
    size: float | None = None,
    *,
    method: Method = "auto",
    seed: int = 0,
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

    Returns:
        A :class:`QuadMesh` whose first nodes are the boundary nodes (outer loop then holes, in
        the order given), ``z = 0``; ``info["blocks"]`` reports the method of each region.

    Raises:
        GeometryError: the region is invalid (see :func:`prepare_region`).
        MeshingError: the method asked for could not mesh the region.
        OptionError: unknown method or bad size.
    """
    if method not in METHOD_NAMES:
        raise OptionError(f"unknown method {method!r}: use {', '.join(METHOD_NAMES)}")
    t0 = time.perf_counter()
    points, loops = prepare_region(outer, holes, size)
    order = [m for m in AUTO_ORDER if m in METHODS] if method == "auto" else [method]
    xy, quads, block = run_methods(points, loops, order)
    info = {"blocks": [block], "seconds": time.perf_counter() - t0, "seed": seed}
    return QuadMesh(xy, quads, info=info)
