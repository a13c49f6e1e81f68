"""The block-decomposition environment of the paper (section 4.1), as a Gymnasium env.

State: a simply connected region (boundary nodes about h apart, counter-clockwise, an even node
total) cut so far into blocks. The points of interest are the nodes whose interior angle in
their block exceeds ``reflex_angle`` (the paper's alpha_t; :data:`dmsh_cad.decompose.REFLEX_ANGLE`
by default), less the nodes on a sampled curve (``dmsh_cad.decompose.SMOOTH_RATIO``), the nodes
that already end a cut and those given up. Each step targets the most reflex of them over all
blocks, ``v0``.

Observation (a ``Dict``, for SB3's ``MultiInputPolicy``):

* ``"vector"``: ``(20,)`` float32, the meshing agent's polar state at ``v0`` on its block's loop
  (:func:`agents.envs.state.observe`, ``L_target = h``, the block's share of the domain's area as
  the area ratio) and ``alpha / 2 pi``, the interior angle at ``v0``;
* ``"image"``: ``(2, S, S)`` uint8 grayscale views drawn with OpenCV: the global view (the target
  block's bounding box, its material 255, the domain's other blocks 96, the void 0) and the
  local view, centred on ``v0`` at ``zoom`` (5x) and turned so that the bisector at ``v0``
  points up; both with a crosshair at ``v0`` (inverted pixels).

Action: ``Box([-1], [1])``, the steering ``a0``: the ray leaves ``v0`` at
``phi = a0 * (alpha / 2) * eta`` from the bisector (``eta`` :data:`dmsh_cad.decompose.STEER_ETA`),
its first hit snapped to the nearer free node of the segment it meets; the split is scored and
checked by :func:`dmsh_cad.decompose.evaluate_split` and made by
:func:`dmsh_cad.decompose.apply_cuts`, the code the pipeline's decomposition stage runs (its
rules: inside the block, 30 degrees or more at both ends, at least h long and clear of the
boundary, both new blocks two elements wide). Parity is the interval program's
(:meth:`BlockEnv.final_blocks`): no boundary edge is bisected.

Reward of a valid split: its score, the weighted sum of the paper's terms as the geometric
splitter weighs them (:data:`dmsh_cad.decompose.SPLIT_WEIGHTS`): orthogonality of the four
angles the cut leaves (the largest weight), balance of the two blocks' perimeters, progress
(one per reflex node the split removes: ``v0``, and the far end where it was reflex too) and a
penalty for ending near a CAD vertex. An invalid action gets ``invalid_penalty`` and changes
nothing; after ``max_failures`` of them in a row ``v0`` is given up (``giveup_penalty``), as the
geometric splitter leaves a reflex node without a valid split. The episode terminates when no
point of interest is left; ``info["success"]`` when no reflex node is left but smooth ones.

``expert_action()`` is the geometric splitter's choice at ``v0`` (the best valid candidate of
:func:`dmsh_cad.decompose.reflex_split_candidates`; ``0`` where none is valid).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from agents.block.domains import concave_domain
from agents.envs.state import STATE_DIM
from agents.envs.state import observe as mesher_state
from agents.geometry.loops import interior_angles, signed_area
from agents.hole.domains import HoledDomain
from dmsh_cad.decompose import (
    REFLEX_ANGLE,
    Split,
    _smooth_nodes,
    _split_geometry,
    _steering,
    apply_cuts,
    choose_split,
    evaluate_split,
    reflex_split_candidates,
)

__all__ = ["BlockEnv", "VECTOR_DIM", "render_block_views", "bisector"]

VECTOR_DIM = STATE_DIM + 1
"""The vector observation: the meshing agent's state at ``v0`` and the interior angle there."""
GRID_SNAP = 1e-6
"""An action this close to one of the geometric splitter's steering values is read as it."""
_SHIFT = 4  # OpenCV's fixed-point bits: vertices drawn at 1/16 pixel
MATERIAL, CONTEXT = 255, 96


def bisector(points: np.ndarray, loop: np.ndarray, k: int) -> tuple[np.ndarray, float]:
    """The unit bisector pointing into the block at node ``loop[k]`` and its interior angle."""
    p = points[loop]
    en = p[(k + 1) % len(p)] - p[k]
    alpha = float(interior_angles(p)[k])
    a = np.arctan2(en[1], en[0]) + 0.5 * alpha  # counter-clockwise from the next edge
    return np.array([np.cos(a), np.sin(a)]), alpha


def _pixels(xy: np.ndarray, centre, scale: float, rot: np.ndarray, c: float) -> np.ndarray:
    q = (xy - centre) @ rot.T * scale
    return np.rint(np.column_stack([c + q[:, 0], c - q[:, 1]]) * (1 << _SHIFT)).astype(np.int32)


def _draw(points, blocks, target: int, centre, scale: float, rot, size: int) -> np.ndarray:
    img = np.zeros((size, size), np.uint8)
    c = 0.5 * (size - 1)
    for b, blk in enumerate(blocks):
        value = MATERIAL if b == target else CONTEXT
        cv2.fillPoly(img, [_pixels(points[blk[0]], centre, scale, rot, c)], value, cv2.LINE_8, _SHIFT)
    return img


def _crosshair(img: np.ndarray, row: int, col: int, arm: int) -> None:
    n = img.shape[0]
    mark = np.zeros(img.shape, dtype=bool)
    if 0 <= row < n:
        mark[row, max(col - arm, 0) : min(col + arm + 1, n)] = True
    if 0 <= col < n:
        mark[max(row - arm, 0) : min(row + arm + 1, n), col] = True
    img[mark] = 255 - img[mark]


def render_block_views(
    points: np.ndarray, blocks: Sequence[Sequence[np.ndarray]], target: int, v0: int,
    up: np.ndarray, size: int = 64, zoom: float = 5.0,
) -> np.ndarray:
    """``(2, S, S)`` uint8: the global and the local grayscale view (see the module)."""
    points = np.asarray(points, dtype=np.float64)
    xy = points[np.asarray(blocks[target][0])]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    scale = (size - 3) / max(float((hi - lo).max()), 1e-300)
    eye = np.eye(2)
    glob = _draw(points, blocks, target, 0.5 * (lo + hi), scale, eye, size)
    c = 0.5 * (size - 1)
    rel = (points[v0] - 0.5 * (lo + hi)) * scale
    _crosshair(glob, int(np.rint(c - rel[1])), int(np.rint(c + rel[0])), max(1, size // 21))
    turn = np.pi / 2 - np.arctan2(up[1], up[0])  # the bisector to +y, which is up in the image
    rot = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    local = _draw(points, blocks, target, points[v0], zoom * scale, rot, size)
    _crosshair(local, int(np.rint(c)), int(np.rint(c)), max(1, size // 8))
    return np.stack([glob, local])


class BlockEnv(gym.Env):
    """Split a concave region at its reflex nodes, one single-ray cut per step.

    Args:
        image_size: the views' side S in pixels.
        zoom: the local view's magnification over the global one.
        reflex_angle: the interior angle (radians) above which a node is a point of interest.
        max_steps: steps after which an episode is truncated (default ``2 (max_failures + 1)``
            per reflex node of the domain).
        max_failures: invalid actions in a row after which ``v0`` is given up.
        invalid_penalty, giveup_penalty: the rewards of an invalid action and of giving up.
        domains: a pool to draw from at reset (default: :func:`agents.block.domains.concave_domain`
            afresh from the env's generator).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        image_size: int = 64,
        zoom: float = 5.0,
        reflex_angle: float = REFLEX_ANGLE,
        max_steps: int | None = None,
        max_failures: int = 4,
        invalid_penalty: float = -1.0,
        giveup_penalty: float = -5.0,
        domains: Sequence[HoledDomain] | None = None,
    ):
        if image_size < 16:
            raise ValueError(f"image_size must be at least 16, got {image_size}")
        if not np.pi < reflex_angle < 2 * np.pi:
            raise ValueError(f"reflex_angle must lie in (pi, 2 pi), got {reflex_angle!r}")
        self.image_size, self.zoom = int(image_size), float(zoom)
        self.reflex_angle = float(reflex_angle)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.max_failures = int(max_failures)
        self.invalid_penalty, self.giveup_penalty = float(invalid_penalty), float(giveup_penalty)
        self.domains = list(domains) if domains is not None else None
        s = self.image_size
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, shape=(2, s, s), dtype=np.uint8),
                "vector": spaces.Box(-np.inf, np.inf, shape=(VECTOR_DIM,), dtype=np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.domain: HoledDomain | None = None

    # -- setup ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        domain = options.get("domain")
        for _ in range(100 if domain is None else 0):  # drawn: one with a point of interest
            if self.domains:
                domain = self.domains[int(self.np_random.integers(len(self.domains)))]
            else:
                domain = concave_domain(self.np_random)
            if self._has_target(domain):
                break
        if not isinstance(domain, HoledDomain):
            raise TypeError(f"options['domain'] must be a HoledDomain, got {type(domain).__name__}")
        if domain.n_holes:
            raise ValueError("the block environment takes simply connected domains (cut the holes first)")
        if domain.n_nodes % 2:
            raise ValueError(f"the domain has {domain.n_nodes} boundary nodes: it needs an even total")
        self.domain = domain
        self.points, self.size, self.corner = domain.points, domain.size, domain.corner
        self.blocks: list[tuple[np.ndarray, ...]] = [tuple(domain.loops)]
        self.cuts: list[tuple[int, int]] = []
        self.used = np.zeros(len(self.points), dtype=bool)
        self.failed = np.zeros(len(self.points), dtype=bool)
        self.smooth = _smooth_nodes(self.points, list(domain.loops), self.corner)
        self.area = float(signed_area(self.points[domain.loops[0]]))
        self._fails, self.steps = 0, 0
        self._select()
        reflex = max(1, self.reflex_left)
        self.step_limit = 2 * (self.max_failures + 1) * reflex if self.max_steps is None else self.max_steps
        return self._obs(), self._info(None)

    def _has_target(self, domain: HoledDomain) -> bool:
        loop = domain.loops[0]
        smooth = _smooth_nodes(domain.points, list(domain.loops), domain.corner)[loop]
        return bool(((interior_angles(domain.points[loop]) > self.reflex_angle) & ~smooth).any())

    # -- points of interest -----------------------------------------------------------------
    def _reflex(self, loop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ang = interior_angles(self.points[loop])
        return ang, (ang > self.reflex_angle) & ~self.smooth[loop]

    @property
    def reflex_left(self) -> int:
        """Reflex nodes left in all blocks (given up or not; smooth ones not counted)."""
        return int(sum(self._reflex(blk[0])[1].sum() for blk in self.blocks))

    def _select(self) -> None:
        best = None
        for b, blk in enumerate(self.blocks):
            ang, reflex = self._reflex(blk[0])
            ok = reflex & ~self.used[blk[0]] & ~self.failed[blk[0]]
            for k in np.flatnonzero(ok):
                if best is None or ang[k] > best[0]:
                    best = (float(ang[k]), b, int(k))
        if best is None:
            self.target = None
            return
        _, b, k = best
        loop = self.blocks[b][0]
        self.target = (b, k, int(loop[k]))

    def _obs(self) -> dict:
        s = self.image_size
        if self.target is None:
            return {"image": np.zeros((2, s, s), np.uint8), "vector": np.zeros(VECTOR_DIM, np.float32)}
        b, k, v = self.target
        loop = self.blocks[b][0]
        up, alpha = bisector(self.points, loop, k)
        ratio = float(signed_area(self.points[loop])) / self.area
        vec = np.append(mesher_state(self.points[loop], k, self.size, ratio), alpha / (2 * np.pi))
        img = render_block_views(self.points, self.blocks, b, v, up, s, self.zoom)
        return {"image": img, "vector": vec.astype(np.float32)}

    def _info(self, split: Split | None, reward_terms: dict | None = None) -> dict:
        return {
            "blocks": tuple(tuple(lp.copy() for lp in blk) for blk in self.blocks),
            "cuts": tuple(self.cuts),
            "target": self.target,
            "valid": None if split is None else bool(split.valid),
            "reason": "" if split is None else split.reason,
            "terms": dict(reward_terms or {}),
            "reflex_left": self.reflex_left,
            "success": self.reflex_left == 0,
        }

    # -- the geometric splitter -------------------------------------------------------------
    def expert_split(self) -> Split | None:
        """The geometric splitter's split at ``v0`` (None: no valid one)."""
        if self.target is None:
            return None
        b, _k, v = self.target
        cands = reflex_split_candidates(
            self.points, self.blocks[b][0], v, self.size, corner=self.corner, used=self.used,
            reflex_angle=self.reflex_angle,
        )
        return choose_split(cands)

    def expert_action(self) -> np.ndarray:
        sp = self.expert_split()
        return np.array([0.0 if sp is None else sp.a0], dtype=np.float32)

    def _on_grid(self, v: int, a0: float) -> float:
        """``a0`` read as the geometric splitter's own steering value where it is within
        :data:`GRID_SNAP` of one: a float32 action cannot hold the values that extend a
        boundary edge exactly, and such a ray runs along a row of nodes, where the snap of its
        hit is a tie decided at 1e-16 (the expert's action would replay another split)."""
        b = self.target[0]
        _, g = _split_geometry(self.points, self.blocks[b][0], v, self.size, self.used, self.corner)
        grid = _steering(self.points, g, v)
        k = int(np.argmin(np.abs(grid - a0)))
        return float(grid[k]) if abs(grid[k] - a0) <= GRID_SNAP else a0

    # -- step -------------------------------------------------------------------------------
    def step(self, action):
        if self.target is None:
            if self.steps == 0:  # a domain given with nothing to split: over at once
                self.steps = 1
                return self._obs(), 0.0, True, False, self._info(None)
            raise RuntimeError("the episode is over: call reset()")
        self.steps += 1
        b, _k, v = self.target
        loop = self.blocks[b][0]
        a0 = self._on_grid(v, float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0)))
        split = evaluate_split(
            self.points, loop, v, self.size, a0, corner=self.corner, used=self.used,
            reflex_angle=self.reflex_angle,
        )
        terms = {"invalid": 0.0, "giveup": 0.0}
        if split.valid:
            from dmsh_cad.decompose import SPLIT_WEIGHTS

            terms.update({key: SPLIT_WEIGHTS[key] * float(val) for key, val in split.terms.items()})
            children = apply_cuts(self.points, self.blocks[b], [split.cut])
            self.blocks[b : b + 1] = children
            self.used[list(split.cut)] = True
            self.cuts.append((int(split.cut[0]), int(split.cut[1])))
            self._fails = 0
        else:
            terms["invalid"] = self.invalid_penalty
            self._fails += 1
            if self._fails >= self.max_failures:
                self.failed[v] = True
                terms["giveup"] = self.giveup_penalty
                self._fails = 0
        self._select()
        terminated = self.target is None
        truncated = not terminated and self.steps >= self.step_limit
        reward = float(sum(terms.values()))
        return self._obs(), reward, terminated, truncated, self._info(split, terms)

    # -- result -----------------------------------------------------------------------------
    def final_blocks(self):
        """The blocks with their cuts sampled by the decomposition stage's interval program, as
        :meth:`agents.envs.hole_env.HoleEnv.final_blocks` has them: ``(xy, regions, ids)``."""
        from dmsh_cad.planar_layout import region_cuts, sampled_blocks

        kinds = ["split"] * len(self.blocks) if self.cuts else ["whole"]
        rc = region_cuts(self.points, self.cuts, self.blocks, kinds)
        xy, regions, _types, ids = sampled_blocks(self.points, list(self.domain.loops), rc, self.size)
        return xy, regions, ids
