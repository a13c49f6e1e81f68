"""The hole agent as the decomposition stage's hole chooser (``decompose="agent"``).

:class:`AgentHoleChooser` is a :data:`dmsh_cad.decompose.HoleChooser`: for the hole the stage
targets (the environment's target, :func:`dmsh_cad.decompose.next_hole`) it renders the
observation as :class:`agents.envs.hole_env.HoleEnv` does for that state
(:func:`agents.envs.hole_env.observe`), takes the policy's deterministic action and makes its
cut as a step would (:func:`agents.envs.hole_env.action_cut`, scored by
``evaluate_hole_cut``). With ``samples=K`` it also draws K actions of the policy and keeps, of
the valid ones and the deterministic one, the one of best environment reward
(:func:`agents.envs.hole_env.cut_terms`; a tie keeps the deterministic action). Where no action
of the agent is valid the geometric chooser cuts that hole (a *fallback*, counted).

Every decision is a function of its state alone: the sampled actions are drawn from a generator
seeded by a digest of the state (points, block, hole, size, the nodes already used), so the
same face decomposes the same way however often, and in whatever order, the layout asks
(:func:`dmsh_cad.layout.plan_layout` may decompose a face several times); the decisions are
kept, and asked again they are not recomputed.

:func:`load_chooser` loads the weights (``$DMSH_HOLE_WEIGHTS``, else
``agents/weights/hole.pt``, with ``hole.json`` beside them) and says how to train them where
they are missing.
"""

from __future__ import annotations

import hashlib
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.envs.hole_env import REWARD_WEIGHTS, action_cut, cut_terms, observe
from dmsh_cad.decompose import HoleCut, geometric_hole_cut

__all__ = ["WEIGHTS", "WEIGHTS_ENV", "AgentHoleChooser", "weights_path", "load_chooser"]

WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "hole.pt"
"""The shipped weights of the hole agent (the card ``hole.json`` beside them)."""
WEIGHTS_ENV = "DMSH_HOLE_WEIGHTS"
"""Environment variable naming another weights file (a ``hole.pt`` with its ``hole.json``)."""
TRAIN_COMMAND = "python -m agents.train hole"
INFERENCE_THREADS = 1
"""Torch threads for one decision's forward pass (restored after): the network is small (a
64x64 pair of views, batch 1 + K), and on this machine's two cores, shared with other work,
two threads took 50-90 ms a pass where one takes 2.5 ms (2026-12-17, a training run beside)."""

_POLICIES: dict[tuple[str, int], object] = {}  # (path, mtime) -> HolePolicy: one load a process


def weights_path() -> Path:
    """The weights ``decompose="agent"`` uses: ``$DMSH_HOLE_WEIGHTS`` where set, else
    :data:`WEIGHTS`."""
    env = os.environ.get(WEIGHTS_ENV)
    return Path(env) if env else WEIGHTS


def _policy(path: Path):
    from dmsh_cad.errors import DependencyMissing

    card = path.with_suffix(".json")
    for f in (path, card):
        if not f.is_file():
            raise DependencyMissing(
                f"decompose='agent' needs the hole agent's weights, and {f} is not there: "
                f"train them with `{TRAIN_COMMAND}` (its run's hole.pt and hole.json), or set "
                f"{WEIGHTS_ENV} to a trained hole.pt"
            )
    try:
        from agents.hole.networks import HolePolicy
    except ImportError as exc:  # pragma: no cover - torch is a core dependency
        raise DependencyMissing(
            f"the hole agent needs torch ({exc}): pip install torch==2.13.0"
        ) from None
    key = (str(path.resolve()), path.stat().st_mtime_ns)
    if key not in _POLICIES:
        _POLICIES[key] = HolePolicy.load(path)
    return _POLICIES[key]


def load_chooser(
    weights: str | os.PathLike | None = None, samples: int = 0, seed: int = 0
) -> AgentHoleChooser:
    """A fresh :class:`AgentHoleChooser` (its own decisions and counts) on the policy of
    ``weights`` (default :func:`weights_path`; each file is loaded once per process).

    Raises:
        DependencyMissing: the weights file or its ``.json`` card is missing (the message
            names it and the training command).
    """
    path = weights_path() if weights is None else Path(weights)
    return AgentHoleChooser(_policy(path), samples=samples, seed=seed, source=str(path))


@dataclass(frozen=True)
class _Decision:
    points: bytes  # digest of the points the decision was made on
    cut: HoleCut | None
    source: str  # "agent", "fallback" (the geometric chooser's) or "none" (no valid cut)
    sampled: bool  # a sampled action beat the deterministic one
    seconds: float


def _digest(*parts) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    for p in parts:
        h.update(np.ascontiguousarray(p).tobytes() if isinstance(p, np.ndarray) else repr(p).encode())
    return h.digest()


class AgentHoleChooser:
    """A hole chooser from a :class:`agents.hole.networks.HolePolicy` (see the module).

    Args:
        policy: the policy (``act(obs, deterministic, n)``; its ``generator`` is reseeded per
            decision when sampling).
        samples: K, the sampled actions tried beside the deterministic one (0: deterministic
            only).
        zoom: the local view's magnification, as the environment the policy was trained in.
        weights: the reward weights that rank the candidates (:data:`REWARD_WEIGHTS`).
        seed: mixed into each decision's sampling seed.
        source: where the policy came from, for :meth:`info`.
    """

    def __init__(
        self,
        policy,
        *,
        samples: int = 0,
        zoom: float = 5.0,
        weights: Mapping[str, float] = REWARD_WEIGHTS,
        seed: int = 0,
        source: str = "",
    ):
        if int(samples) < 0:
            raise ValueError(f"samples must be 0 or more, got {samples}")
        self.policy = policy
        self.samples = int(samples)
        self.zoom = float(zoom)
        self.weights = weights
        self.seed = int(seed)
        self.source = source
        self.image_size = int(policy.actor.config.image_size)
        self.decisions: dict[bytes, _Decision] = {}

    def __call__(
        self, points, loops, hole: int, size: float, *, used=None, corner=None
    ) -> HoleCut | None:
        """The cut of hole ``hole`` of the block ``loops`` (a :data:`dmsh_cad.decompose.HoleChooser`)."""
        points = np.asarray(points, dtype=np.float64)
        loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
        used_b = np.zeros(len(points), bool) if used is None else np.asarray(used, bool)
        corner_b = None if corner is None else np.asarray(corner, bool)
        pts = _digest(points)
        key = _digest(pts, hole, float(size), np.packbits(used_b), corner_b, *loops)
        if key not in self.decisions:
            self.decisions[key] = self._decide(pts, key, points, loops, hole, size, used_b, corner_b)
        return self.decisions[key].cut

    def _actions(self, obs: np.ndarray, key: bytes) -> list[np.ndarray]:
        """The deterministic action, then the samples (seeded by the state's digest)."""
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(INFERENCE_THREADS)
        try:
            actions = [np.asarray(self.policy.act(obs, deterministic=True), dtype=np.float64)]
            if self.samples:
                self.policy.generator.manual_seed(int.from_bytes(key[:7], "little") ^ self.seed)
                drawn = self.policy.act(obs, deterministic=False, n=self.samples)
                actions.extend(np.asarray(drawn, dtype=np.float64).reshape(-1, 2))
        finally:
            torch.set_num_threads(threads)
        return actions

    def _decide(self, pts, key, points, loops, hole, size, used, corner) -> _Decision:
        t = time.perf_counter()
        obs = observe(points, loops, hole, self.image_size, self.zoom)
        actions = self._actions(obs, key)
        best, best_reward, best_k = None, -np.inf, -1
        for k, a in enumerate(actions):
            cut = action_cut(points, loops, hole, size, a, used=used, corner=corner)
            if not cut.valid:
                continue
            if len(actions) == 1:
                best, best_k = cut, k
                break
            reward = sum(cut_terms(points, loops, cut, self.weights)[0].values())
            if reward > best_reward:
                best, best_reward, best_k = cut, reward, k
        source = "agent"
        if best is None:
            best = geometric_hole_cut(points, loops, hole, size, used=used, corner=corner)
            source = "none" if best is None else "fallback"
        return _Decision(pts, best, source, best_k > 0, time.perf_counter() - t)

    def info(self, kept: Iterable[tuple[np.ndarray, Iterable]] | None = None) -> dict:
        """What the chooser did.

        Args:
            kept: the regions of the final mesh whose cuts were kept, as ``(points, cuts)``
                (the points the decisions were made on, the cuts as node pairs); None: every
                decision counts as kept.

        Returns:
            ``weights`` and ``samples``; ``holes_by_agent`` and ``fallbacks``: the holes whose
            cuts are in ``kept``, cut by the agent and by the geometric chooser in its place;
            over every decision asked: ``decisions``, ``no_cut`` (holes neither could cut),
            ``sampled_better`` (a sampled action kept over the deterministic one),
            ``seconds`` and ``seconds_per_hole``.
        """
        ds = list(self.decisions.values())
        if kept is None:
            found = [d for d in ds if d.cut is not None]
        else:
            by_points: dict[bytes, list[_Decision]] = {}
            for d in ds:
                if d.cut is not None:
                    by_points.setdefault(d.points, []).append(d)
            found = []
            for points, cuts in kept:
                have = {frozenset((int(a), int(b))) for a, b in cuts}
                for d in by_points.get(_digest(np.asarray(points, dtype=np.float64)), []):
                    if all(frozenset(c) in have for c in d.cut.cuts):
                        found.append(d)
        seconds = float(sum(d.seconds for d in ds))
        return {
            "weights": self.source,
            "samples": self.samples,
            "holes_by_agent": sum(d.source == "agent" for d in found),
            "fallbacks": sum(d.source == "fallback" for d in found),
            "decisions": len(ds),
            "no_cut": sum(d.source == "none" for d in ds),
            "sampled_better": sum(d.sampled for d in ds),
            "seconds": seconds,
            "seconds_per_hole": seconds / len(ds) if ds else 0.0,
        }
