"""The hole-decomposition environment of the paper (section 5.1), as a Gymnasium env.

State: a holed region (boundary nodes about h apart, outer loop counter-clockwise, holes
clockwise, an even node total) cut so far into blocks. Each step targets the largest hole left
(by area, over all blocks: the order of the geometric chooser, ``dmsh_cad.decompose``) and
puts the agent at that hole's pole of inaccessibility ``v0`` (the point the cut's rays leave).

Observation: ``(2, S, S)`` uint8 binary masks drawn with OpenCV, 1 on the block's material
(inside its outer loop, outside its holes), 0 elsewhere:

* channel 0, the global view: the bounding box of the block that holds the target hole (the
  remaining geometry the cut acts on), scaled uniformly to the image with a one-pixel margin;
* channel 1, the local view: centred on ``v0`` at ``zoom`` (5x: 20 % of the global span).

Both carry a crosshair at ``v0`` (the pixels of a ``+`` inverted, so it shows on material and
in the void alike; arms of ``S/8`` in the local view, ``S/21`` in the global one, which tells
the agent which hole is the target). Image rows run from +y down, columns along +x, so an
action angle is the angle seen in the image.

Action: ``Box([-1, -1], [1, 1])``, the two ray angles ``theta_i = pi a_i`` (radians from +x).
The cut is scored by ``dmsh_cad.decompose.evaluate_hole_cut`` (the rules of a cut: inside the
block, ends at 30 degrees or more, at least h long and 0.8 h clear of the boundary, both rays
on one loop, the new blocks at least two elements wide) and made by ``apply_cuts``, the one
cutting implementation the pipeline uses. Every cut runs between existing boundary nodes;
parity is left to the decomposition stage's interval program, which gives each cut its node
count (:meth:`HoleEnv.final_blocks`): no boundary edge is ever bisected.

Reward, ``R = R_action + sum over the new blocks b of R_outcome(b)`` (paper eq. in 5.1.3):

* ``R_action = w_inc * I - w_sep * exp(-(dtheta / sigma)^2 / 2)``: ``dtheta`` the angle between
  the two rays (in [0, pi]), ``sigma = 15 degrees`` (the paper's Gaussian on rays closer than
  15 degrees, the width ``dmsh_cad.decompose`` uses too); ``I`` the mean over the four cut
  ends (each cut's end on the hole and on the wall it reaches) of ``cos(phi)``, phi the angle
  between the cut and the wall normal at that node (normal to the chord of the node's two
  neighbours): 1 for a cut meeting the wall at right angles (0 for an invalid action, which
  has no cut).
* ``R_outcome(b) = w1 S(b) + w2 A(b) + w3 R_asp(b)``: ``S`` = area / convex hull area of the
  block's outer loop (a block still holding holes is judged by its outer loop: the holes will
  be cut later); ``A`` = the mean over the angles the cuts leave in the block at their ends of
  ``cos(2 d)``, d the angle's distance to the nearest multiple of 90 degrees (90 or more),
  and -1 under 30 degrees (1 at 90 or 180, 0 at 45 or 135, -0.5 just above 30); ``R_asp`` =
  short over long side of the block's minimum-area bounding rectangle.

Where the paper is silent this module chooses, as follows. The weights (:data:`REWARD_WEIGHTS`)
are not given: convexity weighs most (w1 = 2), as the paper asks for dual rays. The paper's
angle score and aspect ratio are meant for coarse polygons; on a boundary sampled at h most
angles are near 180 degrees and the shortest and longest edges are the sampling's, so the
angle score takes only the angles the cut changes (at its ends) and the aspect ratio the
block's bounding rectangle. The paper's incidence names the "impacted wall"; both walls a cut
joins are impacted, so both count.

Invalid actions (no admissible cut): ``invalid_penalty`` plus the separation term, and the
state is unchanged: the agent tries again. The hole section of the paper does not say; its
meshing environment lets the agent retry after an invalid action and ends the episode only at
a limit of failures in a row. Here that limit ends the hole's turn, not the episode: after
``max_failures`` failures in a row on one hole it is given up (``giveup_penalty``), as the
geometric chooser gives up a hole without a valid cut and goes on with the others, and it is
tried again if its block is cut later (the chooser does the same). The episode terminates when
no hole is left to target; ``info["success"]`` when no hole is left at all. ``max_steps``
truncates.

The masks hold 0 and 1 (not 0 and 255): a features extractor takes them as they are.

``expert_action()`` is the geometric chooser's action for the current state; an episode it
plays makes exactly the cuts of ``dmsh_cad.decompose.decompose(..., reflex=False)`` (the
float32 action is read back as the chooser's own angle: :data:`GRID_SNAP`).

The pieces of a step are functions of the state, for the pipeline's agent chooser
(:mod:`agents.hole.chooser`) to see and score an action exactly as the environment does: the
target is :func:`dmsh_cad.decompose.next_hole`'s, :func:`observe` renders it from
:func:`target_pole`, :func:`action_cut` makes the action's cut, :func:`cut_terms` its reward.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType

import cv2
import gymnasium as gym
import numpy as np
import shapely
from gymnasium import spaces

from agents.geometry.loops import interior_angles
from agents.geometry.poles import pole_of_inaccessibility
from agents.hole.domains import HoledDomain, generated_domain
from dmsh_cad.decompose import (
    MIN_END_ANGLE,
    N_HOLE_DIRS,
    SEPARATION_SIGMA,
    HoleCut,
    apply_cuts,
    choose_hole_cut,
    evaluate_hole_cut,
    hole_cut_candidates,
    next_hole,
)

__all__ = [
    "HoleEnv",
    "REWARD_WEIGHTS",
    "TERMS",
    "render_views",
    "target_pole",
    "observe",
    "action_cut",
    "cut_terms",
    "angles_to_action",
    "action_to_angles",
    "block_quality",
]

REWARD_WEIGHTS: Mapping[str, float] = MappingProxyType(
    {
        "separation": 2.0,  # the Gaussian on rays closer than about 15 degrees (a penalty)
        "incidence": 1.0,
        "convexity": 2.0,  # w1: the paper weights convexity up for dual rays
        "angle": 1.0,  # w2
        "aspect": 1.0,  # w3
    }
)
"""Weights of the reward terms (each term in about [-1, 1] before its weight)."""
TERMS = ("separation", "incidence", "convexity", "angle", "aspect", "invalid", "giveup")
"""The keys of ``info["terms"]``: each a weighted contribution; they sum to the reward."""
GRID_SNAP = 1e-6
"""An action angle this close (radians) to one of the geometric chooser's ray directions
(``2 pi k / N_HOLE_DIRS``) is read as that direction, computed as the chooser computes it. A
float32 action cannot hold those angles exactly, and on CAD faces a ray from a hole's pole
often passes exactly through a node or a segment's midpoint, where the hit's snap is a tie
decided at 1e-16: without this the expert's action would replay another cut than the
chooser's (seen on nist_ftc09). 1e-6 rad moves a ray by 1e-6 of its length: nothing else."""
_GRID = 2 * np.pi * np.arange(N_HOLE_DIRS) / N_HOLE_DIRS  # as hole_cut_candidates has them
_SHIFT = 4  # OpenCV's fixed-point bits: vertices drawn at 1/16 pixel


def action_to_angles(action) -> tuple[float, float]:
    """``(theta1, theta2)`` radians in [-pi, pi] of an action in [-1, 1]^2 (clipped)."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
    return float(np.pi * a[0]), float(np.pi * a[1])


def _on_grid(theta: float) -> float:
    """``theta``, or the chooser's direction within :data:`GRID_SNAP` of it."""
    k = int(np.rint(theta / (2 * np.pi / N_HOLE_DIRS))) % N_HOLE_DIRS
    off = abs(float(np.angle(np.exp(1j * (theta - _GRID[k])))))
    return float(_GRID[k]) if off < GRID_SNAP else theta


def angles_to_action(theta: Sequence[float]) -> np.ndarray:
    """``(2,)`` float32 action of two ray angles (any radians, wrapped to [-pi, pi])."""
    th = np.angle(np.exp(1j * np.asarray(theta, dtype=np.float64)))
    return (th / np.pi).astype(np.float32)


def _to_pixels(xy: np.ndarray, centre: np.ndarray, scale: float, pixel_centre: float):
    px = (xy[:, 0] - centre[0]) * scale + pixel_centre
    py = pixel_centre - (xy[:, 1] - centre[1]) * scale
    return np.rint(np.column_stack([px, py]) * (1 << _SHIFT)).astype(np.int32)


def _mask(loops_xy, centre, scale, size: int, pixel_centre: float) -> np.ndarray:
    img = np.zeros((size, size), np.uint8)
    cv2.fillPoly(img, [_to_pixels(loops_xy[0], centre, scale, pixel_centre)], 1, cv2.LINE_8, _SHIFT)
    holes = [_to_pixels(lp, centre, scale, pixel_centre) for lp in loops_xy[1:]]
    if holes:
        cv2.fillPoly(img, holes, 0, cv2.LINE_8, _SHIFT)
    return img


def _crosshair(img: np.ndarray, row: int, col: int, arm: int) -> None:
    """Invert the pixels of a ``+`` of half-length ``arm`` at ``(row, col)``, in place."""
    n = img.shape[0]
    mark = np.zeros_like(img, dtype=bool)
    if 0 <= row < n:
        mark[row, max(col - arm, 0) : min(col + arm + 1, n)] = True
    if 0 <= col < n:
        mark[max(row - arm, 0) : min(row + arm + 1, n), col] = True
    img[mark] ^= 1


def render_views(
    points: np.ndarray, loops: Sequence[np.ndarray], agent, size: int = 64, zoom: float = 5.0
) -> np.ndarray:
    """The two binary views of a block seen from ``agent`` (see the module docstring).

    Args:
        points: ``(n, 2)`` float node coordinates.
        loops: the block's loops (outer first), index arrays into ``points``.
        agent: ``(2,)`` the agent's position (the target hole's pole).
        size: image side S in pixels.
        zoom: the local view's magnification over the global one.

    Returns:
        ``(2, S, S)`` uint8 in {0, 1}: the global view, then the local view.
    """
    agent = np.asarray(agent, dtype=np.float64)
    xy = [np.asarray(points)[np.asarray(lp)] for lp in loops]
    allxy = np.concatenate(xy)
    lo, hi = allxy.min(axis=0), allxy.max(axis=0)
    scale = (size - 3) / max(float((hi - lo).max()), 1e-300)  # pixels 1 .. S - 2
    mid = 0.5 * (size - 1)
    glob = _mask(xy, 0.5 * (lo + hi), scale, size, mid)
    row = int(np.rint(mid - (agent[1] - 0.5 * (lo[1] + hi[1])) * scale))
    col = int(np.rint(mid + (agent[0] - 0.5 * (lo[0] + hi[0])) * scale))
    _crosshair(glob, row, col, max(1, size // 21))
    c = size // 2
    local = _mask(xy, agent, zoom * scale, size, float(c))
    _crosshair(local, c, c, max(1, size // 8))
    return np.stack([glob, local])


def target_pole(points: np.ndarray, loop: np.ndarray) -> np.ndarray:
    """``(2,)`` where the agent sits for a hole: its pole of inaccessibility, the point the
    cut's rays leave (as :func:`dmsh_cad.decompose.evaluate_hole_cut` casts them)."""
    return pole_of_inaccessibility(np.asarray(points)[np.asarray(loop)])[0]


def observe(
    points: np.ndarray, block: Sequence[np.ndarray], hole: int, size: int = 64, zoom: float = 5.0
) -> np.ndarray:
    """The observation of a state whose target is hole ``hole`` of ``block``: ``(2, S, S)``
    uint8, :func:`render_views` from the hole's :func:`target_pole`."""
    return render_views(points, block, target_pole(points, block[hole]), size, zoom)


def action_cut(
    points: np.ndarray,
    block: Sequence[np.ndarray],
    hole: int,
    size: float,
    action,
    *,
    used=None,
    corner=None,
) -> HoleCut:
    """The cut of an action ``(2,)`` in [-1, 1]^2 on hole ``hole`` of ``block``, scored by
    :func:`dmsh_cad.decompose.evaluate_hole_cut` (angles near the chooser's grid read as the
    grid's: :data:`GRID_SNAP`)."""
    theta = tuple(_on_grid(t) for t in action_to_angles(action))
    return evaluate_hole_cut(points, block, hole, size, theta, used=used, corner=corner)


def cut_terms(
    points: np.ndarray,
    block: Sequence[np.ndarray],
    cut: HoleCut,
    weights: Mapping[str, float] = REWARD_WEIGHTS,
) -> tuple[dict[str, float], list, list[dict[str, float]]]:
    """The reward terms of a step that tries ``cut`` on ``block`` (see the module).

    Returns:
        ``(terms, children, quality)``: the weighted terms keyed as :data:`TERMS` (``invalid``
        and ``giveup`` 0: the environment's own penalties), the blocks the cut makes and
        their :func:`block_quality` (both empty for an invalid cut, whose terms are its
        separation only).
    """
    terms = dict.fromkeys(TERMS, 0.0)
    th = cut.theta
    dth = abs(float(np.angle(np.exp(1j * (th[0] - th[1])))))
    terms["separation"] = -weights["separation"] * float(np.exp(-0.5 * (dth / SEPARATION_SIGMA) ** 2))
    if not cut.valid:
        return terms, [], []
    children = apply_cuts(points, block, cut.cuts)
    terms["incidence"] = weights["incidence"] * _incidence(points, block, cut.cuts)
    ends = [n for c in cut.cuts for n in c]
    quality = [block_quality(points, child, ends) for child in children]
    for key in ("convexity", "angle", "aspect"):
        terms[key] = weights[key] * sum(q[key] for q in quality)
    return terms, children, quality


def _angle_score(angle: np.ndarray) -> np.ndarray:
    """The paper's angle score of the angles a cut leaves: 1 at a multiple of 90 degrees,
    0 half-way between, -1 under 30 degrees."""
    right = 0.5 * np.pi
    dev = np.abs(angle - right * np.maximum(1.0, np.rint(angle / right)))
    return np.where(angle < MIN_END_ANGLE, -1.0, np.cos(2.0 * dev))


def block_quality(points: np.ndarray, block: Sequence[np.ndarray], ends) -> dict[str, float]:
    """The outcome metrics of one new block: ``convexity`` (area over convex hull area of its
    outer loop), ``angle`` (mean angle score of its angles at the nodes in ``ends``, the cut
    ends; 0 where it has none) and ``aspect`` (short over long side of its minimum-area
    bounding rectangle), each unweighted."""
    outer = shapely.Polygon(points[np.asarray(block[0])])
    convexity = float(outer.area / max(outer.convex_hull.area, 1e-300))
    ends = np.asarray(list(ends), dtype=np.int64)
    scores = []
    for lp in block:
        lp = np.asarray(lp)
        at = np.flatnonzero(np.isin(lp, ends))
        if len(at):
            scores.append(_angle_score(interior_angles(points[lp])[at]))
    angle = float(np.concatenate(scores).mean()) if scores else 0.0
    rect = np.asarray(shapely.oriented_envelope(outer).exterior.coords)
    sides = np.linalg.norm(np.diff(rect[:3], axis=0), axis=1)
    aspect = float(sides.min() / max(sides.max(), 1e-300))
    return {"convexity": convexity, "angle": angle, "aspect": aspect}


def _incidence(points: np.ndarray, block: Sequence[np.ndarray], cuts) -> float:
    """Mean ``cos(phi)`` over the cuts' ends: phi between the cut and the wall normal there."""
    nxt, prv = {}, {}
    for lp in block:
        lp = np.asarray(lp)
        for a, b in zip(lp.tolist(), np.roll(lp, -1).tolist()):
            nxt[a], prv[b] = b, a
    vals = []
    for p, q in cuts:
        d = points[q] - points[p]
        d = d / np.linalg.norm(d)
        for x in (p, q):
            t = points[nxt[x]] - points[prv[x]]
            t = t / np.linalg.norm(t)
            vals.append(abs(t[0] * d[1] - t[1] * d[0]))  # |cos| of the angle to the normal
    return float(np.mean(vals))


class HoleEnv(gym.Env):
    """Dual-ray hole cuts of one holed region until no hole is left (see the module).

    ``reset(options={"domain": HoledDomain})``; without options a domain is drawn from
    ``domains`` (when given) or generated (:func:`agents.hole.domains.generated_domain`), with
    ``self.np_random``.

    Args:
        image_size: side S of the two views.
        zoom: the local view's magnification.
        max_steps: steps after which an episode is truncated (default: ``2 (max_failures + 1)``
            per hole of the domain, room for every hole to be given up and tried once more).
        max_failures: invalid actions in a row after which the target hole is given up.
        invalid_penalty: reward of an invalid action (plus its separation term).
        giveup_penalty: added when a hole is given up.
        weights: the reward weights, keyed as :data:`REWARD_WEIGHTS`.
        domains: a pool to draw from at reset (dumped faces, a fixed training set).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        image_size: int = 64,
        zoom: float = 5.0,
        max_steps: int | None = None,
        max_failures: int = 4,
        invalid_penalty: float = -1.0,
        giveup_penalty: float = -5.0,
        weights: Mapping[str, float] = REWARD_WEIGHTS,
        domains: Sequence[HoledDomain] | None = None,
    ):
        if image_size < 16:
            raise ValueError(f"image_size must be at least 16, got {image_size}")
        if set(weights) != set(REWARD_WEIGHTS):
            raise ValueError(f"weights must have the keys {sorted(REWARD_WEIGHTS)}")
        self.image_size = int(image_size)
        self.zoom = float(zoom)
        self.max_steps = None if max_steps is None else int(max_steps)
        self.max_failures = int(max_failures)
        self.invalid_penalty = float(invalid_penalty)
        self.giveup_penalty = float(giveup_penalty)
        self.weights = MappingProxyType(dict(weights))
        self.domains = list(domains) if domains is not None else None
        s = self.image_size
        self.observation_space = spaces.Box(0, 1, shape=(2, s, s), dtype=np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.domain: HoledDomain | None = None

    # -- setup ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        domain = options.get("domain")
        if domain is None:
            if self.domains:
                domain = self.domains[int(self.np_random.integers(len(self.domains)))]
            else:
                domain = generated_domain(self.np_random)
        if not isinstance(domain, HoledDomain):
            raise TypeError(f"options['domain'] must be a HoledDomain, got {type(domain).__name__}")
        if domain.n_holes < 1:
            raise ValueError("the domain has no hole to cut")
        if domain.n_nodes % 2:
            raise ValueError(
                f"the domain has {domain.n_nodes} boundary nodes: it needs an even total"
            )
        self.domain = domain
        self.points = domain.points
        self.size = domain.size
        self.blocks: list[tuple[np.ndarray, ...]] = [tuple(domain.loops)]
        self.kinds: list[str] = ["whole"]
        self.cuts: list[tuple[int, int]] = []
        self.used = np.zeros(len(self.points), dtype=bool)
        self._ident = [0]
        self._fresh = 1
        self._area: dict[tuple[int, int], float] = {}
        self._failed: set[tuple[int, int]] = set()
        self._fails = 0
        self.steps = 0
        self.step_limit = (
            2 * (self.max_failures + 1) * domain.n_holes
            if self.max_steps is None
            else self.max_steps
        )
        self._select()
        return self._obs(), self._info(None, dict.fromkeys(TERMS, 0.0), [])

    # -- the target hole, as the geometric chooser orders them --------------------------------
    def _select(self) -> None:
        target = next_hole(self.points, self.blocks, self._ident, self._failed, self._area)
        if target is None:
            self.target = None
            self.pole = None
            return
        b, hi, self._key = target
        self.target = (b, hi)
        self.pole = target_pole(self.points, self.blocks[b][hi])

    @property
    def holes_left(self) -> int:
        """Holes in all blocks, given up or not."""
        return sum(len(blk) - 1 for blk in self.blocks)

    def _obs(self) -> np.ndarray:
        s = self.image_size
        if self.target is None:
            return np.zeros((2, s, s), dtype=np.uint8)
        block = self.blocks[self.target[0]]
        return render_views(self.points, block, self.pole, s, self.zoom)

    def _info(self, cut: HoleCut | None, terms: dict, quality: list) -> dict:
        return {
            "blocks": tuple(tuple(lp.copy() for lp in blk) for blk in self.blocks),
            "cuts": tuple(self.cuts),
            "target": self.target,
            "pole": None if self.pole is None else self.pole.copy(),
            "holes_left": self.holes_left,
            "valid": None if cut is None else bool(cut.valid),
            "reason": "" if cut is None else cut.reason,
            "theta": None if cut is None else cut.theta,
            "terms": terms,
            "new_blocks": quality,
            "success": self.holes_left == 0,
        }

    # -- the geometric chooser --------------------------------------------------------------
    def expert_cut(self) -> HoleCut | None:
        """The geometric chooser's cut of the target hole (None: it has no valid cut)."""
        if self.target is None:
            return None
        b, hi = self.target
        cands = hole_cut_candidates(self.points, self.blocks[b], hi, self.size, used=self.used)
        return choose_hole_cut(cands)

    def expert_action(self) -> np.ndarray:
        """The geometric chooser's action ``(theta1, theta2) / pi``; where it has no valid cut,
        two opposite rays along x (which the environment rejects like any invalid action)."""
        cut = self.expert_cut()
        return angles_to_action(cut.theta if cut is not None else (0.0, np.pi))

    # -- step -------------------------------------------------------------------------------
    def step(self, action):
        if self.target is None:
            raise RuntimeError("the episode is over: call reset()")
        self.steps += 1
        b, hi = self.target
        block = self.blocks[b]
        cut = action_cut(self.points, block, hi, self.size, action, used=self.used)
        terms, children, quality = cut_terms(self.points, block, cut, self.weights)
        if cut.valid:
            self.blocks[b : b + 1] = children
            self.kinds[b : b + 1] = ["hole cut"] * len(children)
            self._ident[b : b + 1] = range(self._fresh, self._fresh + len(children))
            self._fresh += len(children)
            for end in cut.cuts:
                self.used[list(end)] = True
                self.cuts.append((int(end[0]), int(end[1])))
            self._fails = 0
        else:
            terms["invalid"] = self.invalid_penalty
            self._fails += 1
            if self._fails >= self.max_failures:
                self._failed.add(self._key)
                terms["giveup"] = self.giveup_penalty
                self._fails = 0
        self._select()
        terminated = self.target is None
        truncated = not terminated and self.steps >= self.step_limit
        reward = float(sum(terms.values()))
        return self._obs(), reward, terminated, truncated, self._info(cut, terms, quality)

    # -- result -----------------------------------------------------------------------------
    def final_blocks(self):
        """The blocks with their cuts sampled, the counts chosen by the decomposition stage's
        interval program (:mod:`dmsh_cad.planar_layout`: every block's total even, the given
        boundary nodes kept, each cut's nodes shared by its two blocks).

        Returns:
            ``(xy, regions, ids)``: ``(N, 2)`` float64 nodes (the domain's points first, then
            the cuts' interior nodes), per block ``(points (k, 2), loops)`` in its own
            numbering, and per block ``(k,)`` int64 the index in ``xy`` of each of its points.

        Raises:
            dmsh_cad.MeshingError: the interval program has no solution.
        """
        from dmsh_cad.planar_layout import region_cuts, sampled_blocks

        rc = region_cuts(self.points, self.cuts, self.blocks, self.kinds)
        xy, regions, _types, ids = sampled_blocks(self.points, list(self.domain.loops), rc, self.size)
        return xy, regions, ids
