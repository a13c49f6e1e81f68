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

__all__ = ["expert_action", "run_expert"]

STITCH_BELOW = np.deg2rad(110.0)


def _to_action(env, p: np.ndarray) -> np.ndarray:
    """Creation parameters ``z`` that place the new node at p (clipped to the action box)."""
    from agents.envs.state import local_frame

    f = env._xy(env.front)
    n = len(f)
    i = env.ref
    v0 = f[i]
    frame = local_frame(f, i, env._region())
    dL = frame @ (f[(i - 1) % n] - v0)
    dR = frame @ (f[(i + 1) % n] - v0)
    aL, aR = np.arctan2(dL[1], dL[0]), np.arctan2(dR[1], dR[0])
    if aL < 0:
        aL += 2 * np.pi
    if aR > 0:
        aR -= 2 * np.pi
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


def expert_action(env) -> tuple[int, np.ndarray]:
    """The expert's action for the environment's current reference vertex."""
    f = env._xy(env.front)
    n = len(f)
    i = env.ref
    theta = interior_angles(f)[i]
    v0, vL, vR = f[i], f[(i - 1) % n], f[(i + 1) % n]
    if theta < STITCH_BELOW and _stitch_ok(env):
        return 0, np.zeros(2, dtype=np.float32)
    cands = [vL + vR - v0]
    b = (vL - v0) / np.linalg.norm(vL - v0) + (vR - v0) / np.linalg.norm(vR - v0)
    if np.linalg.norm(b) > 1e-9:
        b /= np.linalg.norm(b)
        # the bisector points into the region at a convex vertex
        for s in (1.0, 0.75, 0.5, 1.3):
            cands.append(v0 + s * env.L * b / max(np.sin(theta / 2), 0.3))
    for p in cands:
        z = _to_action(env, p)
        if _create_ok(env, z):
            return 1, z
    if _stitch_ok(env):
        return 0, np.zeros(2, dtype=np.float32)
    return 1, _to_action(env, cands[0])  # invalid: lets the environment's repair loop act


def run_expert(env, max_steps: int | None = None):
    """Play one episode from the current state; returns (finished, steps, total reward)."""
    total, steps = 0.0, 0
    limit = max_steps or env.max_steps
    while steps < limit:
        obs, r, term, trunc, info = env.step(expert_action(env))
        total += r
        steps += 1
        if term or trunc:
            return bool(info.get("finished")), steps, total
    return False, steps, total
