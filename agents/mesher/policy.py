"""Fast inference for the trained meshing agent, and a batched episode runner.

The shipped file ``agents/weights/mesher.pt`` holds the P-SAC config and the actor's weights;
``mesher.npz`` beside it holds the same actor arrays for numpy alone (with the SHA-256 of the
``.pt`` it was exported from), so that a meshing worker does not import torch (about 2 s per
process) to read ten arrays. :func:`default_policy` reads the ``.npz`` where its hash matches the
``.pt``, else the ``.pt``; ``python -m agents.mesher.policy`` (and ``python -m agents.ship
mesher``) writes it.
:class:`MesherPolicy` copies them into numpy and evaluates the deterministic action (argmax over
the masked type logits, tanh of the mean parameters) with a few matrix products -- about ten
microseconds per call, no autograd, and one call serves a whole batch of observations.
:func:`run_batch` plays many environments at once: one forward pass per step of every episode
still running.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

__all__ = ["WEIGHTS", "NUMPY_WEIGHTS", "MesherPolicy", "run_batch", "default_policy", "model_card", "mesh_loops", "export_numpy"]

WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "mesher.pt"
#: the same actor for numpy alone (:func:`export_numpy`)
NUMPY_WEIGHTS = WEIGHTS.with_suffix(".npz")


class MesherPolicy:
    """The deterministic actor in numpy."""

    def __init__(self, layers, logits, heads, param_dims):
        self.layers = layers  # [(W, b)], ReLU after each
        self.logits = logits  # (W, b)
        self.heads = heads  # {type: (W, b)} -> mean, log_std
        self.param_dims = tuple(param_dims)

    @classmethod
    def from_actor_state(cls, config: dict, state: dict) -> MesherPolicy:
        def wb(prefix):
            return (state[prefix + ".weight"].detach().cpu().numpy().astype(np.float64).T,
                    state[prefix + ".bias"].detach().cpu().numpy().astype(np.float64))

        n_hidden = len(config["actor_hidden"])
        layers = [wb(f"trunk.{2 * i}") for i in range(n_hidden)]
        heads = {k: wb(f"heads.{k}") for k, d in enumerate(config["param_dims"]) if d > 0}
        return cls(layers, wb("logits"), heads, config["param_dims"])

    @classmethod
    def load(cls, path: str | Path = WEIGHTS) -> MesherPolicy:
        """From a ``.pt`` actor file (torch), or a ``.npz`` of :func:`export_numpy` (numpy)."""
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                config = json.loads(str(z["config"]))
                state = {k[len("actor/"):]: z[k] for k in z.files if k.startswith("actor/")}
            return cls.from_arrays(config, state)
        import torch

        sd = torch.load(path, map_location="cpu", weights_only=True)
        return cls.from_actor_state(sd["config"], sd["actor"])

    @classmethod
    def from_arrays(cls, config: dict, state: dict) -> MesherPolicy:
        """:meth:`from_actor_state` for numpy arrays (the same float32 values, so the same
        float64 weights)."""
        return cls.from_actor_state(config, {k: _Array(v) for k, v in state.items()})

    def act(self, obs: np.ndarray, mask: np.ndarray, rng=None):
        """``(types (B,), params (B, 2))`` for ``obs (B, 19)`` and ``mask (B, K)``:
        deterministic (argmax type, mean parameters), or sampled from the policy with ``rng``
        (one generator, or a list of one per row so that a row's draw does not depend on the
        rest of the batch)."""
        x = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        for w, b in self.layers:
            x = np.maximum(x @ w + b, 0.0)
        logits = x @ self.logits[0] + self.logits[1]
        m = np.atleast_2d(np.asarray(mask, dtype=bool))
        m = m | ~m.any(axis=1, keepdims=True)
        logits = np.where(m, logits, -np.inf)
        if rng is None:
            k = logits.argmax(axis=1)
        else:  # Gumbel-max sampling of the masked categorical, and the Gaussian noise
            rows = rng if isinstance(rng, list) else None
            g = np.stack([r.gumbel(size=logits.shape[1]) for r in rows]) if rows else rng.gumbel(size=logits.shape)
            k = (logits + g).argmax(axis=1)
            eps = (np.stack([r.standard_normal(max(self.param_dims)) for r in rows]) if rows
                   else rng.standard_normal((len(x), max(self.param_dims))))
        z = np.zeros((len(x), max(self.param_dims)))
        for t, (w, b) in self.heads.items():
            d = self.param_dims[t]
            out = x @ w + b
            u = out[:, :d]
            if rng is not None:
                log_std = np.clip(out[:, d : 2 * d], -5.0, 2.0)
                u = u + np.exp(log_std) * eps[:, :d]
            sel = k == t
            z[sel, :d] = np.tanh(u)[sel]
        return k, z


_DEFAULT: MesherPolicy | None = None


class _Array:
    """A numpy array where :meth:`MesherPolicy.from_actor_state` expects a tensor."""

    def __init__(self, a: np.ndarray) -> None:
        self._a = np.asarray(a)

    def detach(self) -> _Array:
        return self

    def cpu(self) -> _Array:
        return self

    def numpy(self) -> np.ndarray:
        return self._a


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_numpy(pt: str | Path = WEIGHTS, out: str | Path | None = None) -> Path:
    """Write the actor of ``pt`` (a ``.pt`` actor file) as a ``.npz`` for numpy alone: its
    arrays as stored (float32), its config as JSON and the ``.pt``'s SHA-256; atomically.
    Returns the path written (default: ``pt`` with the suffix ``.npz``)."""
    import torch

    pt = Path(pt)
    out = Path(out) if out is not None else pt.with_suffix(".npz")
    sd = torch.load(pt, map_location="cpu", weights_only=True)
    arrays = {f"actor/{k}": v.detach().cpu().numpy() for k, v in sd["actor"].items()}
    tmp = out.with_name(out.name + ".tmp.npz")
    np.savez(tmp, config=np.array(json.dumps(sd["config"])), source_sha256=np.array(_sha256(pt)), **arrays)
    os.replace(tmp, out)
    return out


def _numpy_copy_matches(pt: Path, npz: Path) -> bool:
    """Whether ``npz`` was exported from this very ``pt`` (its recorded SHA-256)."""
    if not npz.exists():
        return False
    try:
        with np.load(npz, allow_pickle=False) as z:
            return str(z["source_sha256"]) == _sha256(pt)
    except (OSError, KeyError, ValueError):
        return False


def default_policy() -> MesherPolicy | None:
    """The shipped policy (loaded once per process), or None when no weights are shipped: from
    :data:`NUMPY_WEIGHTS` where it was exported from the shipped :data:`WEIGHTS` (no torch),
    else from :data:`WEIGHTS`."""
    global _DEFAULT
    if _DEFAULT is None and WEIGHTS.exists():
        _DEFAULT = MesherPolicy.load(NUMPY_WEIGHTS if _numpy_copy_matches(WEIGHTS, NUMPY_WEIGHTS) else WEIGHTS)
    return _DEFAULT


def model_card() -> dict | None:
    card = WEIGHTS.with_suffix(".json")
    return json.loads(card.read_text()) if card.exists() else None


def run_batch(envs, policy, max_steps: int | None = None, rng=None) -> list[dict]:
    """Play every (already reset) environment to its end with one forward pass per step of all
    the episodes still running; returns per env ``{"finished", "steps", "return"}``.
    ``rng`` samples the actions (None: deterministic; a list: one generator per env)."""
    obs = [env._obs() for env in envs]
    masks = [env._info()["mask"] for env in envs]
    active = list(range(len(envs)))
    out = [{"finished": False, "steps": 0, "return": 0.0} for _ in envs]
    while active:
        r_rows = [rng[i] for i in active] if isinstance(rng, list) else rng
        k, z = policy.act(np.stack([obs[i] for i in active]), np.stack([masks[i] for i in active]), r_rows)
        still = []
        for j, i in enumerate(active):
            o, r, term, trunc, info = envs[i].step((int(k[j]), z[j].astype(np.float32)))
            res = out[i]
            res["steps"] += 1
            res["return"] += r
            obs[i], masks[i] = o, info["mask"]
            if term or trunc or (max_steps and res["steps"] >= max_steps):
                res["finished"] = bool(info.get("finished"))
            else:
                still.append(i)
        active = still
    return out


def _step_budget(loop) -> int:
    """Steps an episode may take: three per quad a uniform mesh of the region would have
    (area over the squared mean edge length), plus two per boundary node, plus 100."""
    from agents.geometry.loops import edge_lengths, signed_area

    loop = np.asarray(loop, dtype=float)
    L = float(edge_lengths(loop).mean())
    return int(3 * abs(signed_area(loop)) / L**2 + 2 * len(loop) + 100)


def mesh_loops(loops_xy, policy: MesherPolicy, *, retries: int = 2, seed: int = 0, max_steps: int | None = None):
    """Mesh several simply connected loops (each counter-clockwise, even) at once.

    The deterministic policy plays every loop in one batch; loops it does not finish are replayed
    up to ``retries`` times with actions sampled from the policy (seeded by ``seed``), again in one
    batch. Returns per loop ``(points, quads, result)`` with ``result["finished"]`` and the
    attempts used; points/quads are the environment's (boundary nodes first, unchanged).
    """
    from agents.envs.mesh_env import MeshEnv

    # one generator per loop, from the seed and the loop's own nodes: a loop's sampled retries do
    # not depend on which other loops share its batch
    rngs = [np.random.default_rng([seed, len(lp), int(abs(np.asarray(lp)).sum() * 1e6) % 2**32]) for lp in loops_xy]
    results: list = [None] * len(loops_xy)
    todo = list(range(len(loops_xy)))
    for attempt in range(retries + 1):
        envs = []
        for i in todo:
            env = MeshEnv(max_steps=max_steps or _step_budget(loops_xy[i]))
            env.reset(seed=seed, options={"loops": [np.asarray(loops_xy[i], dtype=float)]})
            envs.append(env)
        res = run_batch(envs, policy, rng=None if attempt == 0 else [rngs[i] for i in todo])
        left = []
        for i, env, r in zip(todo, envs, res):
            r["attempts"] = attempt + 1
            P, Q = env.mesh()
            results[i] = (P, Q, r)
            if not r["finished"]:
                left.append(i)
        todo = left
        if not todo:
            break
    return results


if __name__ == "__main__":  # python -m agents.mesher.policy [PT [OUT]]: write the numpy copy
    print(export_numpy(*sys.argv[1:3]))
