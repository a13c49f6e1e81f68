"""A rule-based advancing-front expert for :class:`agents.envs.mesh_env.MeshEnv`.

In the spirit of Zeng & Cheng and of paving: at the reference vertex, close the corner
(stitch) when its angle is small; otherwise place a node that completes a parallelogram on the
two front edges (or, failing that, on the bisector at a fraction of the target size). Every
candidate is tried against the environment's own validity test before it is returned, so the
expert only proposes actions that the environment accepts, when any of its candidates is valid.
"""

from __future__ import annotations

import numpy as np

from agents.geometry.loops import interior_angles

__all__ = ["expert_action", "run_expert", "solve", "STITCH_SCHEDULE"]

STITCH_BELOW = np.deg2rad(110.0)


def _to_action(env, p: np.ndarray) -> np.ndarray:
    """Creation parameters ``z`` that place the new node at p (clipped to the action box)."""
    from agents.envs.state import wedge

    f = env._xy(env.front)
    v0 = f[env.ref]
    frame, aR, aL = wedge(f, env.ref, env._region())
    d = frame @ (p - v0)
    r, ang = np.hypot(*d), np.arctan2(d[1], d[0])
    z0 = 2.0 * r / (env.alpha * env.L) - 1.0
    z1 = 2.0 * (ang - aR) / (aL - aR) - 1.0
    return np.clip(np.array([z0, z1], dtype=np.float32), -1.0, 1.0)


def _stitch_ok(env) -> bool:
    n = len(env.front)
    if n < 6:
        return False
    for start in (env.ref - 1, env.ref - 2):
        ids = [env.front[(start + k) % n] for k in range(4)]
        if env._valid(env._xy(ids)):
            return True
    return False


def _create_ok(env, z: np.ndarray) -> bool:
    saved = (list(env.front), len(env.points))
    out = env._create(z)
    if out is None:
        return False
    env.front, k = saved
    del env.points[k:]
    del env.valence[k:]
    return True


def _score_creation(env, p: np.ndarray) -> float:
    """Quality of the quad a node at p would make, times how healthy it leaves the front (its
    smallest new angle over a right angle, capped at 1)."""
    from agents.geometry.quality import scaled_jacobian

    f = env._xy(env.front)
    n = len(f)
    i = env.ref
    q = np.array([f[(i - 1) % n], f[i], f[(i + 1) % n], p])
    sj = scaled_jacobian(q, np.array([[0, 1, 2, 3]]))[0]
    g = f.copy()
    g[i] = p
    ang = interior_angles(g)[[(i - 1) % n, i, (i + 1) % n]]
    return float(sj * min(1.0, ang.min() / (np.pi / 2)))


def expert_action(env, stitch_below: float = STITCH_BELOW) -> tuple[int, np.ndarray]:
    """The expert's action for the environment's current reference vertex.

    Stitch a small corner when the environment accepts it; otherwise the best valid of a few
    creation candidates (the parallelogram on the two front edges, bisector points at several
    distances, points either side of the bisector), scored by :func:`_score_creation`.
    """
    f = env._xy(env.front)
    n = len(f)
    i = env.ref
    theta = interior_angles(f)[i]
    v0, vL, vR = f[i], f[(i - 1) % n], f[(i + 1) % n]
    if theta < stitch_below and _stitch_ok(env):
        return 0, np.zeros(2, dtype=np.float32)
    cands = [vL + vR - v0]
    b = (vL - v0) / np.linalg.norm(vL - v0) + (vR - v0) / np.linalg.norm(vR - v0)
    if np.linalg.norm(b) > 1e-9:
        b /= np.linalg.norm(b)
        reach = env.L / max(np.sin(theta / 2), 0.3)
        for s_ in (1.0, 0.75, 0.5, 0.3, 1.3):
            cands.append(v0 + s_ * reach * b)
    scored = []
    for p in cands:
        z = _to_action(env, p)
        if _create_ok(env, z):
            scored.append((_score_creation(env, p), z))
    for z1 in (-0.35, 0.35, -0.6, 0.6):
        for z0 in (0.0, -0.4):
            z = np.array([z0, z1], dtype=np.float32)
            if _create_ok(env, z):
                p = _node_at(env, z)
                scored.append((_score_creation(env, p), z))
    if scored:
        best = max(scored, key=lambda t: t[0])
        if _stitch_ok(env) and theta < np.deg2rad(150.0) and best[0] < 0.3:
            return 0, np.zeros(2, dtype=np.float32)
        return 1, best[1]
    if _stitch_ok(env):
        return 0, np.zeros(2, dtype=np.float32)
    return 1, _to_action(env, cands[0])  # invalid: lets the environment's repair loop act


def _node_at(env, z: np.ndarray) -> np.ndarray:
    """Where a creation with parameters z would put its node."""
    saved = (list(env.front), len(env.points))
    out = env._create(z)
    p = env.points[-1].copy() if out is not None else None
    env.front, k = saved
    del env.points[k:]
    del env.valence[k:]
    return p


def run_expert(env, max_steps: int | None = None, stitch_below: float = STITCH_BELOW):
    """Play one episode from the current state; returns (finished, steps, total reward)."""
    total, steps = 0.0, 0
    limit = max_steps or env.max_steps
    while steps < limit:
        obs, r, term, trunc, info = env.step(expert_action(env, stitch_below))
        total += r
        steps += 1
        if term or trunc:
            return bool(info.get("finished")), steps, total
    return False, steps, total


#: the stitching thresholds the expert tries, one episode each, until one finishes
STITCH_SCHEDULE = (STITCH_BELOW, np.deg2rad(125.0), np.deg2rad(95.0))


def solve(env, options: dict, seed: int = 0):
    """Reset with ``options`` and play episodes over :data:`STITCH_SCHEDULE` until one
    finishes; returns (finished, steps of the last episode, threshold used)."""
    for th in STITCH_SCHEDULE:
        env.reset(seed=seed, options=options)
        finished, steps, _ = run_expert(env, stitch_below=th)
        if finished:
            return True, steps, th
    return False, steps, th
