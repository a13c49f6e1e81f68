"""Decomposition of a planar block into smaller blocks by straight cuts between boundary nodes.

Two stages, each a loop of *choose* then *cut* (the paper's "Hole Decomposition" and "Block
Decomposition" environments, with a geometric chooser in place of the agents):

1. **Hole cuts.** From a hole's pole of inaccessibility two rays at angles ``(theta1, theta2)``
   leave the hole and run on to the first other loop; the two cuts split the block in two (to
   the outer loop) or join two holes into one (to another hole). Largest hole first, until no
   hole left has a valid cut.
2. **Reflex splits.** In each block, one ray from a node of its outer loop whose interior angle
   exceeds ``reflex_angle``, at ``phi = a0 * (alpha / 2) * eta`` from the bisector. A block that
   kept holes (none had a valid cut) is split too; its splits end on the outer loop, never on a
   hole (that would join two loops, not part two blocks), and each hole goes to one side.

Choosing is kept apart from cutting: ``hole_cut_candidates`` / ``reflex_split_candidates`` score
the actions of the paper's action spaces on a grid (``evaluate_hole_cut`` / ``evaluate_split``
score one action, an agent's), ``choose_hole_cut`` / ``choose_split`` is the geometric chooser
that a learned agent replaces, and ``apply_cuts`` is the one cutting implementation. The hole
stage asks a :data:`HoleChooser` for each hole's cut (``decompose(..., hole_chooser=...)``):
:func:`geometric_hole_cut` by default, the hole agent's (:mod:`agents.hole.chooser`) in its place.

Every cut is a straight segment between two existing boundary nodes (a ray's hit snaps to the
nearer free node of the segment hit); a node ends at most one cut. Lengths are in units of
``size`` (h, the element length; boundary nodes are about h apart).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import shapely

from agents.geometry.loops import interior_angles, signed_area
from agents.geometry.poles import pole_of_inaccessibility
from agents.geometry.predicates import segments_intersect
from dmsh_cad.errors import GeometryError, OptionError

__all__ = [
    "Decomposition",
    "HoleCut",
    "Split",
    "hole_cut_candidates",
    "evaluate_hole_cut",
    "choose_hole_cut",
    "geometric_hole_cut",
    "HoleChooser",
    "next_hole",
    "reflex_split_candidates",
    "evaluate_split",
    "choose_split",
    "apply_cuts",
    "decompose",
    "REFLEX_ANGLE",
    "HOLE_WEIGHTS",
    "SPLIT_WEIGHTS",
]

MIN_END_ANGLE = np.deg2rad(30.0)
"""Least angle a cut leaves between itself and the boundary at its ends: less is a sliver."""
MIN_CUT_LENGTH = 1.0
"""Shortest cut (in h): a shorter one joins walls nearer than one element and has no inner node."""
CUT_CLEARANCE = 0.8
"""Least distance (in h) from a cut to the boundary away from its ends (and between the two cuts
of a hole): nodes are about h apart, a wall nearer leaves elements thinner than h along it."""
END_WINDOW = 2.0
"""Boundary within this arc length (in h) of a cut's end is judged by the end angle, not by the
clearance: a wall met at the least angle (30 degrees) is 2 h * sin(30) = h from the cut there."""
MIN_POLE = 1.0
"""Least inscribed radius (in h) of a block a cut leaves: narrower is under two elements wide."""
POLE_TOLERANCE = 0.05
"""Precision (in h) of an inscribed radius computed exactly: enough for a threshold of ~h."""
REFLEX_ANGLE = np.deg2rad(200.0)
"""Default interior angle above which a node is split: a curve sampled at h turns far less at a
node (a hole of 18 nodes turns by 20 degrees), a corner the mesher cannot wrap around more."""
SMOOTH_RATIO = 0.5
"""A node is on a sampled curve, not at a corner, when both its neighbours on the input loop turn
the same way by at least this share of its own turn: `decompose` does not split such nodes (a
hole of 16 nodes is 202.5 degrees at each), the mesher follows the curve."""
CORNER_NEAR = 1.5
"""A cut ending within this distance (in h) of a CAD vertex, but not on it, squeezes the element
at the vertex: the nodes next to a vertex are about h from it."""
SEPARATION_SIGMA = np.deg2rad(15.0)
"""Width of the paper's Gaussian penalty on two hole rays closer than 15 degrees."""
CLEARANCE_CAP = 3.0
"""Clearance (in h) past which a cut is no better: three elements of room is room enough."""
STEER_ETA = 0.9
"""The paper's safety factor eta: a steered ray stays off the node's two boundary edges."""
N_STEER = 21
"""Steering actions a0 on the grid in [-1, 1] (the two edge extensions are added)."""
N_HOLE_DIRS = 36
"""Ray angles per hole in `decompose`: 10 degrees apart; the actions are pairs of them."""
_CHUNK = 2  # candidates given the block-level check at a time

HOLE_WEIGHTS: Mapping[str, float] = MappingProxyType(
    {
        "incidence": 3.0,  # cuts meeting both walls at right angles: what a structured mesh wants
        "convexity": 2.0,  # the paper weights convexity up for dual rays
        "length": 1.0,
        "clearance": 0.5,
        "separation": -2.0,
        "corner": -1.0,
    }
)
"""Weights of a hole cut's terms (each in about [-1, 1]); its score is the weighted sum."""
SPLIT_WEIGHTS: Mapping[str, float] = MappingProxyType(
    {"orthogonality": 3.0, "balance": 1.0, "progress": 1.0, "corner": -1.0}
)
"""Weights of a reflex split's terms; its score is the weighted sum."""

_REASONS = (
    "",
    "no wall hit",
    "node already ends a cut",
    "ray re-enters its hole",
    "cut shorter than h",
    "angle under 30 degrees at an end",
    "cut crosses or touches the boundary",
    "cut passes too close to the boundary",
    "rays end on different loops",
    "the two cuts share a node",
    "the two cuts are too close",
    "a new block is narrower than two elements",
    "unchecked: its upper bound is below the best valid score",
    "unchecked: a better candidate is valid",
    "split ray ends on a hole",
)
_NARROW, _UNCHECKED_HOLE, _UNCHECKED_SPLIT, _ON_HOLE = 11, 12, 13, 14
Cut = tuple[int, int]
Block = tuple[np.ndarray, ...]


@dataclass(frozen=True)
class Decomposition:
    """Blocks of a region and the cuts that made them.

    Attributes:
        cuts: ``(a, b)`` boundary node indices of each cut, in the order made.
        blocks: per block its loops, outer counter-clockwise first, then holes clockwise; each
            a cyclic read-only ``int64`` array of node indices. A step ``loop[k] -> loop[k+1]``
            whose two nodes are the ends of one cut traverses that cut.
        kinds: per block how it was last made: ``"whole"``, ``"hole cut"`` or ``"split"``.
    """

    cuts: tuple[Cut, ...]
    blocks: tuple[Block, ...]
    kinds: tuple[str, ...]

    def __post_init__(self):
        object.__setattr__(self, "cuts", tuple((int(a), int(b)) for a, b in self.cuts))
        blocks = []
        for blk in self.blocks:
            loops = [np.array(lp, dtype=np.int64) for lp in blk]
            for lp in loops:
                lp.setflags(write=False)
            blocks.append(tuple(loops))
        object.__setattr__(self, "blocks", tuple(blocks))
        object.__setattr__(self, "kinds", tuple(self.kinds))
        if len(self.kinds) != len(self.blocks):
            raise OptionError(f"{len(self.blocks)} blocks but {len(self.kinds)} kinds")
        if bad := set(self.kinds) - {"whole", "hole cut", "split"}:
            raise OptionError(f"unknown block kind(s) {sorted(bad)}")


@dataclass(frozen=True)
class HoleCut:
    """A dual-ray hole cut: the action ``theta`` and what it makes.

    Attributes:
        hole: index of the hole in the block's loops.
        theta: the two ray angles (radians, from the +x axis).
        cuts: the two cuts ``(p, q)``, p on the hole; -1 where a ray found no node.
        target: index of the loop both rays end on (0: the outer loop), -1 when they differ.
        terms: the score's terms, keyed as ``HOLE_WEIGHTS``.
        score: weighted sum of the terms; for an unchecked candidate an upper bound of it (its
            convexity term is then a bound too).
        checked: whether the block-level terms (convexity, inscribed radii) were computed.
        valid: checked, and every rule holds.
        reason: why it is not valid ("" when valid).
    """

    hole: int
    theta: tuple[float, float]
    cuts: tuple[Cut, Cut]
    target: int
    terms: Mapping[str, float]
    score: float
    checked: bool
    valid: bool
    reason: str


@dataclass(frozen=True)
class Split:
    """A single-ray split from a reflex node.

    Attributes:
        vertex: the reflex node.
        a0: the steering action in [-1, 1]: ``phi = a0 * (alpha / 2) * STEER_ETA`` from the
            bisector, counter-clockwise positive.
        cut: ``(vertex, w)``; w is -1 where the ray found no node.
        terms: the score's terms, keyed as ``SPLIT_WEIGHTS``.
        score: weighted sum of the terms (all cheap: exact whether checked or not).
        checked: whether the two new blocks' inscribed radii were computed.
        valid, reason: as in `HoleCut`.
    """

    vertex: int
    a0: float
    cut: Cut
    terms: Mapping[str, float]
    score: float
    checked: bool
    valid: bool
    reason: str


@dataclass(frozen=True)
class _Geometry:
    """A block's boundary as segments, with per-node lookups (arrays over all points)."""

    loops: tuple[np.ndarray, ...]
    seg_a: np.ndarray  # (M,) start node of each boundary segment, loop after loop
    seg_b: np.ndarray  # (M,) end node
    seg_loop: np.ndarray  # (M,) loop of each segment
    nxt: np.ndarray  # (n,) next node along its loop (-1 off the block)
    prv: np.ndarray  # (n,) previous node
    loop_of: np.ndarray  # (n,) loop of each node (-1 off the block)
    pos: np.ndarray  # (n,) position of each node in its loop
    arc: np.ndarray  # (n,) arc length from the loop's first node
    shoelace: np.ndarray  # (n,) sum of x_k y_k+1 - x_k+1 y_k over the loop's edges before it
    perimeter: np.ndarray  # (L,)
    shoelace_total: np.ndarray  # (L,) twice each loop's signed area
    diameter: float  # of the outer loop's bounding box
    size: float
    used: np.ndarray  # (n,) bool: node already ends a cut
    near_corner: np.ndarray  # (n,) bool: within CORNER_NEAR h of a CAD vertex, not one


def _geometry(points, loops, size, used, corner) -> _Geometry:
    n = len(points)
    loops = tuple(np.asarray(lp, dtype=np.int64) for lp in loops)
    nxt, prv, loop_of, pos = (np.full(n, -1, np.int64) for _ in range(4))
    arc, shoe = np.zeros(n), np.zeros(n)
    per, shoe_tot = np.zeros(len(loops)), np.zeros(len(loops))
    for i, lp in enumerate(loops):
        if lp.ndim != 1 or len(lp) < 3 or lp.min() < 0 or lp.max() >= n:
            raise GeometryError(f"loop {i} needs at least 3 node indices within the points")
        nx = np.roll(lp, -1)
        nxt[lp], prv[nx], loop_of[lp], pos[lp] = nx, lp, i, np.arange(len(lp))
        seg = np.linalg.norm(points[nx] - points[lp], axis=1)
        cross = points[lp, 0] * points[nx, 1] - points[nx, 0] * points[lp, 1]
        arc[lp] = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
        shoe[lp] = np.concatenate([[0.0], np.cumsum(cross)[:-1]])
        per[i], shoe_tot[i] = seg.sum(), cross.sum()
    seg_a = np.concatenate(loops)
    used = np.zeros(n, bool) if used is None else np.asarray(used, bool)
    if used.shape != (n,):
        raise OptionError(f"used must be ({n},) bool, got shape {used.shape}")
    near = np.zeros(n, bool)
    if corner is not None:
        corner = np.asarray(corner, bool)
        if corner.shape != (n,):
            raise OptionError(f"corner must be ({n},) bool, got shape {corner.shape}")
        if corner.any():
            d = np.linalg.norm(points[seg_a][:, None] - points[corner][None], axis=2)
            near[seg_a] = (d.min(axis=1) < CORNER_NEAR * size) & ~corner[seg_a]
    diameter = float(np.linalg.norm(np.ptp(points[loops[0]], axis=0)))
    return _Geometry(
        loops,
        seg_a,
        nxt[seg_a],
        loop_of[seg_a],
        nxt,
        prv,
        loop_of,
        pos,
        arc,
        shoe,
        per,
        shoe_tot,
        diameter,
        float(size),
        used,
        near,
    )


def _sweep(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Counter-clockwise angle from u to v in [0, 2 pi), broadcast over leading axes."""
    ang = np.arctan2(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0], (u * v).sum(axis=-1))
    return np.where(ang < 0, ang + 2 * np.pi, ang)


def _point_segment_distance(p, a, b) -> np.ndarray:
    """Distance from points p to segments a-b, broadcast over leading axes."""
    abx, aby = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apy = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    t = np.clip((apx * abx + apy * aby) / np.maximum(abx * abx + aby * aby, 1e-300), 0.0, 1.0)
    dx, dy = apx - t * abx, apy - t * aby
    return np.sqrt(dx * dx + dy * dy)


def _segment_distance(a0, a1, b0, b1) -> np.ndarray:
    """Distance between segments that do not cross, broadcast over leading axes."""
    return np.minimum(
        np.minimum(_point_segment_distance(a0, b0, b1), _point_segment_distance(a1, b0, b1)),
        np.minimum(_point_segment_distance(b0, a0, a1), _point_segment_distance(b1, a0, a1)),
    )


def _squareness(angle: np.ndarray) -> np.ndarray:
    """1 at a multiple of 90 degrees, 0 half-way between, -0.5 at 30 degrees."""
    right = 0.5 * np.pi
    dev = np.abs(angle - right * np.maximum(1.0, np.rint(angle / right)))
    return np.cos(2.0 * dev)


def _first_hit(points, g: _Geometry, origin, direction, exclude, tmin, segs=None):
    """First boundary segment each ray meets: ``(segment, u)``, segment -1 where none.

    Args:
        origin, direction: ``(K, 2)`` rays.
        exclude: ``(K,)`` node whose incident segments are skipped (-1: none).
        tmin: least ray parameter of a hit.
        segs: the segments to test (default all the block's).
    """
    segs = np.arange(len(g.seg_a)) if segs is None else segs
    s0, s1 = points[g.seg_a[segs]], points[g.seg_b[segs]]
    e = s1 - s0
    w = s0[None] - origin[:, None]
    d = direction[:, None]
    den = d[..., 0] * e[None, :, 1] - d[..., 1] * e[None, :, 0]
    ok = np.abs(den) > 1e-300
    den = np.where(ok, den, 1.0)
    t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
    u = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / den
    ok &= (t > tmin) & (u >= -1e-9) & (u <= 1 + 1e-9)  # a ray through a node hits it
    ok &= (g.seg_a[segs][None] != exclude[:, None]) & (g.seg_b[segs][None] != exclude[:, None])
    t = np.where(ok, t, np.inf)
    j = np.argmin(t, axis=1)
    k = np.arange(len(origin))
    return np.where(np.isfinite(t[k, j]), segs[j], -1), u[k, j]


def _snap(g: _Geometry, seg: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The nearer free end node of each segment hit (-1 where none is free or nothing was hit)."""
    s = np.maximum(seg, 0)
    near = np.where(u < 0.5, g.seg_a[s], g.seg_b[s])
    far = np.where(u < 0.5, g.seg_b[s], g.seg_a[s])
    out = np.where(~g.used[near], near, np.where(~g.used[far], far, -1))
    return np.where(seg >= 0, out, -1)


def _check_cuts(points, g: _Geometry, a: np.ndarray, b: np.ndarray) -> dict[str, np.ndarray]:
    """The rules a single cut must keep, for ``K`` cuts ``a[k] -> b[k]`` at once.

    Returns arrays: ``reason`` (K,) index into ``_REASONS`` (0: valid), ``sides`` (K, 4) the
    angles at a then at b (each pair sums to the interior angle there), ``length`` and
    ``clearance`` (K,; the distance from the nodes beside the cut, capped at ``CLEARANCE_CAP``
    h).
    """
    h, k = g.size, len(a)
    reason = np.where((a < 0) | (b < 0), 1, 0)
    a, b = np.maximum(a, 0), np.maximum(b, 0)
    pa, pb = points[a], points[b]
    reason[(reason == 0) & (g.used[a] | g.used[b] | (a == b))] = 2
    length = np.linalg.norm(pb - pa, axis=1)
    reason[(reason == 0) & (length < MIN_CUT_LENGTH * h)] = 4
    sides = np.zeros((k, 4))
    for col, (x, d) in enumerate(((a, pb - pa), (b, pa - pb))):
        en, ep = points[g.nxt[x]] - points[x], points[g.prv[x]] - points[x]
        alpha, beta = _sweep(en, ep), _sweep(en, d)
        sides[:, 2 * col], sides[:, 2 * col + 1] = beta, alpha - beta
    reason[(reason == 0) & (sides.min(axis=1) < MIN_END_ANGLE)] = 5
    # only segments whose boxes come within the capped clearance of the cut's box matter
    cap = CLEARANCE_CAP * h
    s0, s1 = points[g.seg_a], points[g.seg_b]
    live = np.flatnonzero(reason == 0)
    lo, hi = np.minimum(pa[live], pb[live]) - cap, np.maximum(pa[live], pb[live]) + cap
    slo, shi = np.minimum(s0, s1), np.maximum(s0, s1)
    kk, mm = np.nonzero(np.all((slo[None] <= hi[:, None]) & (shi[None] >= lo[:, None]), axis=2))
    kk = live[kk]
    ca, cb, sa, sb = a[kk], b[kk], g.seg_a[mm], g.seg_b[mm]
    incident = (sa == ca) | (sb == ca) | (sa == cb) | (sb == cb)
    dist = _segment_distance(pa[kk], pb[kk], s0[mm], s1[mm])
    cross = segments_intersect(pa[kk], pb[kk], s0[mm], s1[mm], proper=True)
    touch = np.zeros(k, bool)
    touch[kk[(cross | (dist <= 1e-12 * h)) & ~incident]] = True
    reason[(reason == 0) & touch] = 6
    window = incident.copy()
    for x in (ca, cb):
        per = g.perimeter[g.loop_of[x]]
        for end in (sa, sb):
            d = np.abs(g.arc[end] - g.arc[x])
            window |= (g.loop_of[end] == g.loop_of[x]) & (np.minimum(d, per - d) < END_WINDOW * h)
    tight = np.full(k, np.inf)
    np.minimum.at(tight, kk[~window], dist[~window])
    reason[(reason == 0) & (tight < CUT_CLEARANCE * h)] = 7
    # the clearance scored: from nodes beside the cut, not from the walls it ends on (those
    # come near the cut's end whatever its quality, and the end angle judges them)
    ab = pb[kk] - pa[kk]
    t = ((points[sa] - pa[kk]) * ab).sum(axis=1) / np.maximum((ab * ab).sum(axis=1), 1e-300)
    own = (g.loop_of[sa] == g.loop_of[ca]) | (g.loop_of[sa] == g.loop_of[cb])
    beside = ~window & ((t > 0) & (t < 1) | ~own)
    clearance = np.full(k, cap)
    np.minimum.at(
        clearance, kk[beside], _point_segment_distance(points[sa], pa[kk], pb[kk])[beside]
    )
    return {"reason": reason, "sides": sides, "length": length, "clearance": clearance}


def _length_term(length: np.ndarray, g: _Geometry) -> np.ndarray:
    """0 for a cut of one element, -1 for one across the whole block (log scale, in h)."""
    return -np.log(np.maximum(length / g.size, 1.0)) / np.log(max(g.diameter / g.size, np.e))


def _frozen(keys, values) -> Mapping[str, float]:
    return MappingProxyType(dict(zip(keys, values)))


def _score(terms: Mapping[str, np.ndarray], weights: Mapping[str, float]) -> np.ndarray:
    return sum(weights[key] * np.asarray(val, float) for key, val in terms.items())


def _new_blocks(points, g: _Geometry, cut_sets: Sequence[Sequence[Cut]]):
    """Per set of cuts: mean convexity of its new blocks' outer loops, and whether each new
    block has an inscribed radius of ``MIN_POLE`` h or more.

    A block passes at once when a point ``1.05 MIN_POLE`` h inside it from one of its cuts is
    ``MIN_POLE`` h from the whole boundary and the cuts (given the cut rules, that point is in
    the block); the others get GEOS's maximum inscribed circle.
    """
    h = g.size
    shells, polys, owner, samples, sample_of = [], [], [], [], []
    frac = np.array([0.25, 0.5, 0.75])[:, None]
    partner = np.full(len(points), -1, np.int64)
    for i, cuts in enumerate(cut_sets):
        ab = np.array(cuts, dtype=np.int64).reshape(-1, 2)
        partner[ab[:, 0]], partner[ab[:, 1]] = ab[:, 1], ab[:, 0]
        for blk in apply_cuts(points, g.loops, cuts):
            owner.append(i)
            shells.append(points[blk[0]])
            polys.append(blk)
            for lp in blk:  # each cut on the block, in the direction it is walked
                if any(lp is kept for kept in g.loops):  # a loop no cut touches
                    continue
                k = np.flatnonzero(partner[lp] >= 0)
                if not len(k):
                    continue
                k = k[partner[lp[k]] == lp[(k + 1) % len(lp)]]
                u, v = points[lp[k]], points[lp[(k + 1) % len(lp)]]
                n = np.column_stack([u[:, 1] - v[:, 1], v[:, 0] - u[:, 0]])
                n /= np.linalg.norm(n, axis=1)[:, None]
                s = u[:, None] + frac[None] * (v - u)[:, None] + 1.05 * MIN_POLE * h * n[:, None]
                samples.append(s.reshape(-1, 2))
                sample_of.extend([len(owner) - 1] * len(s) * len(frac))
        partner[ab.ravel()] = -1
    owner = np.array(owner)
    idx = np.repeat(np.arange(len(shells)), [len(s) for s in shells])
    shell = shapely.polygons(shapely.linearrings(np.concatenate(shells), indices=idx))
    convex = shapely.area(shell) / shapely.area(shapely.convex_hull(shell))
    fat = np.zeros(len(owner), bool)
    if samples:
        sp = np.concatenate(samples)
        d = _point_segment_distance(sp[:, None], points[g.seg_a][None], points[g.seg_b][None])
        ends = np.array([c for cuts in cut_sets for c in cuts], dtype=np.int64)
        cut_of = np.repeat(np.arange(len(cut_sets)), [len(cuts) for cuts in cut_sets])
        sample_of = np.array(sample_of)
        dc = _point_segment_distance(
            sp[:, None], points[ends[:, 0]][None], points[ends[:, 1]][None]
        )
        dc[owner[sample_of][:, None] != cut_of[None]] = np.inf  # only its own set's cuts
        clear = np.minimum(d.min(axis=1), dc.min(axis=1)) >= MIN_POLE * h
        fat[sample_of[clear]] = True
    if not fat.all():
        rest = np.flatnonzero(~fat)
        geoms = [
            shapely.Polygon(points[polys[r][0]], [points[lp] for lp in polys[r][1:]]) for r in rest
        ]
        circle = shapely.maximum_inscribed_circle(np.array(geoms), tolerance=POLE_TOLERANCE * h)
        fat[rest] = shapely.length(circle) >= MIN_POLE * h
    m = len(cut_sets)
    conv = np.bincount(owner, convex, m) / np.maximum(np.bincount(owner, minlength=m), 1)
    ok = np.bincount(owner, ~fat, m) == 0
    return conv, ok


def _convexity_bound(points, g: _Geometry, p, q, target, i, j) -> np.ndarray:
    """Upper bound of a hole cut's convexity term, per pair, from shoelace sums alone.

    A new block's hull holds the polygon with the hole's arc (and a target hole's arc) between
    the cut ends replaced by its chord, so area / that polygon's area bounds area / hull area
    (where that polygon is simple, as it is for convex holes). A block left with the outer loop
    untouched (cuts to another hole) keeps its convexity, which is exact.
    """

    def cross(a, b):
        return points[a, 0] * points[b, 1] - points[b, 0] * points[a, 1]

    def arc(a, b):  # along the loop from node a to node b
        d = g.shoelace[b] - g.shoelace[a]
        return np.where(g.pos[b] >= g.pos[a], d, d + g.shoelace_total[g.loop_of[a]])

    pi, pj, qi, qj = (np.maximum(x, 0) for x in (p[i], p[j], q[i], q[j]))
    to_hole = target[i] > 0
    cuts_1, cuts_2 = cross(pj, qj) + cross(qi, pi), cross(pi, qi) + cross(qj, pj)
    out_1, out_2 = arc(qj, qi), arc(qi, qj)
    area_1 = arc(pi, pj) + cuts_1 + out_1
    area_2 = arc(pj, pi) + cuts_2 + out_2
    hull_1 = cross(pi, pj) + cuts_1 + np.where(to_hole, cross(qj, qi), out_1)
    hull_2 = cross(pj, pi) + cuts_2 + np.where(to_hole, cross(qi, qj), out_2)
    with np.errstate(divide="ignore", invalid="ignore"):
        c1 = np.where(hull_1 > area_1, area_1 / hull_1, 1.0)
        c2 = np.where(hull_2 > area_2, area_2 / hull_2, 1.0)
    shell = points[g.loops[0]]
    kept = signed_area(shell) / shapely.area(shapely.convex_hull(shapely.polygons(shell)))
    bridge = np.where(area_1 > 0, c1, c2)
    return np.where(to_hole, 0.5 * (bridge + kept), 0.5 * (c1 + c2))


def _hole_rays(points, g: _Geometry, hole: int, theta: np.ndarray):
    """Rays from the hole's pole: per ray its cut ``(p, q)``, the loop it ends on, a reason."""
    centre, _ = pole_of_inaccessibility(points[g.loops[hole]])
    k = len(theta)
    d = np.column_stack([np.cos(theta), np.sin(theta)])
    on_hole = np.flatnonzero(g.seg_loop == hole)
    seg, u = _first_hit(points, g, np.repeat(centre[None], k, 0), d, np.full(k, -1), 0.0, on_hole)
    p = _snap(g, seg, u)
    # the second leg leaves from the snapped node along the ray: only q's snap bends the cut
    seg2, u2 = _first_hit(points, g, points[np.maximum(p, 0)], d, p, 1e-9 * g.size)
    seg2 = np.where(p < 0, -1, seg2)
    q = _snap(g, seg2, u2)
    target = np.where(seg2 >= 0, g.seg_loop[np.maximum(seg2, 0)], -1)
    fail = np.where((seg < 0) | (seg2 < 0), 1, np.where((p < 0) | (q < 0), 2, 0))
    fail[(fail == 0) & (target == hole)] = 3
    return p, q, target, fail


def _hole_cuts(points, g, hole, theta, i, j, *, check_all, keep_all) -> list[HoleCut]:
    """Score the ray pairs ``(theta[i[k]], theta[j[k]])``, best first.

    ``keep_all``: return every pair (else the admissible ones, one per distinct pair of cuts).
    """
    h = g.size
    p, q, target, fail = _hole_rays(points, g, hole, theta)
    chk = _check_cuts(points, g, p, q)
    reason = np.where(fail > 0, fail, chk["reason"])
    inc = _squareness(chk["sides"]).mean(axis=1)
    pa, pb = points[np.maximum(p, 0)], points[np.maximum(q, 0)]
    mutual = _segment_distance(pa[i], pb[i], pa[j], pb[j])
    close = segments_intersect(pa[i], pb[i], pa[j], pb[j]) | (mutual < CUT_CLEARANCE * h)
    why = np.where(reason[i] > 0, reason[i], reason[j])
    why[(why == 0) & (target[i] != target[j])] = 8
    why[(why == 0) & ((p[i] == p[j]) | (q[i] == q[j]))] = 9
    why[(why == 0) & close] = 10
    ok = why == 0
    dth = np.abs(np.angle(np.exp(1j * (theta[i] - theta[j]))))
    corner = (g.near_corner[np.maximum(p, 0)] & (p >= 0)).astype(float)
    corner += g.near_corner[np.maximum(q, 0)] & (q >= 0)
    clear = np.minimum(np.minimum(chk["clearance"][i], chk["clearance"][j]), mutual) / h
    terms = {
        "incidence": 0.5 * (inc[i] + inc[j]),
        "convexity": _convexity_bound(points, g, p, q, target, i, j),  # exact once checked
        "length": _length_term(0.5 * (chk["length"][i] + chk["length"][j]), g),
        "clearance": np.minimum(clear, CLEARANCE_CAP) / CLEARANCE_CAP,
        "separation": np.exp(-0.5 * (dth / SEPARATION_SIGMA) ** 2),
        "corner": corner[i] + corner[j],
    }
    bound = _score(terms, HOLE_WEIGHTS)
    conv = terms["convexity"].copy()
    order = np.argsort(-bound, kind="stable")
    if not keep_all:  # the same two cuts from other angles: keep the best-scored pair
        order = order[ok[order]]
        cut_id = np.unique(p * len(points) + q, return_inverse=True)[1]
        one, two = cut_id[i], cut_id[j]  # a cut as one number, then the pair
        keys = (np.minimum(one, two) * len(theta) + np.maximum(one, two))[order]
        order = order[np.sort(np.unique(keys, return_index=True)[1])]
    # block-level check best-first, until no unchecked bound can beat the best valid score
    checked, valid = np.zeros(len(i), bool), np.zeros(len(i), bool)
    best, w_conv = -np.inf, HOLE_WEIGHTS["convexity"]
    admissible = order[ok[order]]
    for start in range(0, len(admissible), _CHUNK):
        chunk = admissible[start : start + _CHUNK]
        if not check_all and best >= bound[chunk[0]]:
            break
        sets = [((p[i[c]], q[i[c]]), (p[j[c]], q[j[c]])) for c in chunk]
        conv[chunk], valid[chunk] = _new_blocks(points, g, sets)
        checked[chunk] = True
        good = chunk[valid[chunk]]
        if len(good):
            exact = bound[good] - w_conv * (terms["convexity"][good] - conv[good])
            best = max(best, float(exact.max()))
    why[checked & ~valid] = _NARROW
    why[ok & ~checked] = _UNCHECKED_HOLE
    terms["convexity"] = conv
    score = _score(terms, HOLE_WEIGHTS)
    order = order[np.argsort(-score[order], kind="stable")]
    cols = list(terms)
    rows = np.column_stack([terms[key][order] for key in cols]).tolist()
    th = np.column_stack([theta[i[order]], theta[j[order]]]).tolist()
    ends = np.column_stack([p[i[order]], q[i[order]], p[j[order]], q[j[order]]]).tolist()
    tgt = np.where(target[i] == target[j], target[i], -1)[order].tolist()
    return [
        HoleCut(hole, (t1, t2), ((a, b), (c, d)), tg, _frozen(cols, row), s, ch, va, _REASONS[r])
        for (t1, t2), (a, b, c, d), tg, row, s, ch, va, r in zip(
            th,
            ends,
            tgt,
            rows,
            score[order].tolist(),
            checked[order].tolist(),
            valid[order].tolist(),
            why[order].tolist(),
        )
    ]


def _inputs(points, loops, size) -> tuple[np.ndarray, list[np.ndarray]]:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or not np.all(np.isfinite(points)):
        raise GeometryError(f"points must be a finite (n, 2) array, got shape {points.shape}")
    if not (np.isfinite(size) and size > 0):
        raise OptionError(f"size must be a positive number, got {size!r}")
    return points, [np.asarray(lp, dtype=np.int64) for lp in loops]


def _hole_geometry(points, loops, hole, size, used, corner):
    points, loops = _inputs(points, loops, size)
    if not 1 <= hole < len(loops):
        raise OptionError(f"hole must index a hole loop (1..{len(loops) - 1}), got {hole}")
    return points, _geometry(points, loops, size, used, corner)


def hole_cut_candidates(
    points,
    loops,
    hole: int,
    size: float,
    *,
    n_dirs: int = N_HOLE_DIRS,
    corner=None,
    used=None,
    check_all: bool = False,
) -> list[HoleCut]:
    """Score the dual-ray cuts of one hole of a block, for every pair of ``n_dirs`` ray angles.

    Rays leave the hole's pole of inaccessibility at ``2 pi k / n_dirs``; each leaves the hole
    at a node p (the hit snapped) and runs on from p, in the same direction, to the first other
    loop, where it snaps to a node q. A pair is admissible when both cuts keep the rules of a
    cut (inside the block, ends at 30 degrees or more, length and clearance of about h or more,
    free end nodes), both end on the same loop and the two cuts keep clear of each other.
    Admissible pairs come back, one per distinct pair of cuts, best first.

    The block-level terms (the new blocks' convexity, and their inscribed radii of at least
    ``MIN_POLE`` h) are computed best-first until no unchecked pair's upper bound can beat the
    best valid one; the rest come back ``checked=False`` with that bound as their score, so
    `choose_hole_cut` picks what it would pick with ``check_all=True`` (every pair checked).

    Args:
        points: ``(n, 2)`` float node coordinates.
        loops: the block's loops (outer counter-clockwise, holes clockwise) as node indices.
        hole: index of the hole in ``loops`` (>= 1).
        size: the element length h.
        n_dirs: number of ray angles.
        corner: optional ``(n,)`` bool, the nodes that are CAD vertices.
        used: optional ``(n,)`` bool, the nodes that already end a cut.
        check_all: give every admissible pair the block-level check.
    """
    points, g = _hole_geometry(points, loops, hole, size, used, corner)
    theta = 2 * np.pi * np.arange(n_dirs) / n_dirs
    i, j = np.triu_indices(n_dirs, 1)
    return _hole_cuts(points, g, hole, theta, i, j, check_all=check_all, keep_all=False)


def evaluate_hole_cut(
    points,
    loops,
    hole: int,
    size: float,
    theta: tuple[float, float],
    *,
    corner=None,
    used=None,
) -> HoleCut:
    """Score one dual-ray action ``theta = (theta1, theta2)`` (an agent's), checked fully."""
    points, g = _hole_geometry(points, loops, hole, size, used, corner)
    th = np.asarray(theta, dtype=np.float64)
    return _hole_cuts(
        points, g, hole, th, np.array([0]), np.array([1]), check_all=True, keep_all=True
    )[0]


def choose_hole_cut(candidates: Sequence[HoleCut]) -> HoleCut | None:
    """The geometric chooser: the valid candidate of highest score (None when none is valid)."""
    valid = [c for c in candidates if c.valid]
    return max(valid, key=lambda c: c.score) if valid else None


HoleChooser = Callable[..., "HoleCut | None"]
"""What the hole stage asks for each hole: ``chooser(points, loops, hole, size, *, used,
corner) -> HoleCut | None``, the arguments as :func:`hole_cut_candidates` takes them (``used``
read-only: the stage marks the ends of the cut it makes), the cut to make (valid, of that hole)
or None: the hole has no cut and stays."""


def geometric_hole_cut(
    points, loops, hole: int, size: float, *, used=None, corner=None
) -> HoleCut | None:
    """The geometric chooser as a :data:`HoleChooser`: the best valid candidate of the grid of
    :data:`N_HOLE_DIRS` ray angles (``choose_hole_cut(hole_cut_candidates(...))``)."""
    return choose_hole_cut(hole_cut_candidates(points, loops, hole, size, used=used, corner=corner))


def next_hole(points, blocks, ident, failed, area) -> tuple[int, int, tuple[int, int]] | None:
    """The hole the hole stage targets next: the largest by area over all blocks, less those
    given up.

    Args:
        points: ``(n, 2)`` float node coordinates.
        blocks: per block its loops (outer first), node indices.
        ident: per block a number that names it for as long as it is not cut.
        failed: keys of the holes given up (see Returns).
        area: key -> the hole's area, a cache this fills in.

    Returns:
        ``(block, hole, key)``: the block's index, the hole's index in its loops, and the key
        ``(ident of the block, the hole's least node)``; None when no hole is left to target.
    """
    best = None
    for b, blk in enumerate(blocks):
        for hi in range(1, len(blk)):
            key = (ident[b], int(blk[hi].min()))
            if key not in area:
                area[key] = -signed_area(points[blk[hi]])
            if key not in failed and (best is None or area[key] > best[0]):
                best = (area[key], b, hi, key)
    return None if best is None else best[1:]


def _splits(points, g: _Geometry, v: int, a0, reflex_angle, *, check_all) -> list[Split]:
    """Score the single-ray splits from node ``v`` at steering actions ``a0``, best first."""
    h, k = g.size, len(a0)
    en, ep = points[g.nxt[v]] - points[v], points[g.prv[v]] - points[v]
    alpha = float(_sweep(en, ep))
    ang = np.arctan2(en[1], en[0]) + 0.5 * alpha * (1.0 + a0 * STEER_ETA)
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    seg, u = _first_hit(points, g, np.repeat(points[v][None], k, 0), d, np.full(k, v), 1e-9 * h)
    w = _snap(g, seg, u)
    chk = _check_cuts(points, g, np.full(k, v), w)
    sides, ww, lp = chk["sides"], np.maximum(w, 0), g.loop_of[v]
    # in a block that kept holes (none of their cuts was valid) a split runs from the outer
    # loop to the outer loop: one to a hole would join two loops, not separate two blocks
    chk["reason"][(chk["reason"] == 0) & (g.loop_of[ww] != lp)] = _ON_HOLE
    run = np.mod(g.arc[ww] - g.arc[v], g.perimeter[lp])
    part = np.stack([run, g.perimeter[lp] - run], axis=1) + chk["length"][:, None]
    was_reflex = sides[:, 2] + sides[:, 3] > reflex_angle
    terms = {
        "orthogonality": _squareness(sides).mean(axis=1),
        "balance": part.min(axis=1) / np.maximum(part.max(axis=1), 1e-300),
        "progress": (sides[:, :2].max(axis=1) <= reflex_angle).astype(float)
        + (was_reflex & (sides[:, 2:].max(axis=1) <= reflex_angle)),
        "corner": (g.near_corner[ww] & (w >= 0)).astype(float),
    }
    score = _score(terms, SPLIT_WEIGHTS)
    why = chk["reason"].copy()
    order = np.argsort(-score, kind="stable")
    checked, valid = np.zeros(k, bool), np.zeros(k, bool)
    admissible = order[why[order] == 0]
    for start in range(0, len(admissible), _CHUNK):
        if not check_all and valid.any():
            break
        chunk = admissible[start : start + _CHUNK]
        _, valid[chunk] = _new_blocks(points, g, [[(v, int(w[c]))] for c in chunk])
        checked[chunk] = True
    why[checked & ~valid] = _NARROW
    why[(why == 0) & ~checked] = _UNCHECKED_SPLIT
    cols = list(terms)
    rows = np.column_stack([terms[key][order] for key in cols]).tolist()
    return [
        Split(int(v), a, (int(v), c), _frozen(cols, row), s, ch, va, _REASONS[r])
        for a, c, row, s, ch, va, r in zip(
            a0[order].tolist(),
            w[order].tolist(),
            rows,
            score[order].tolist(),
            checked[order].tolist(),
            valid[order].tolist(),
            why[order].tolist(),
        )
    ]


def _steering(points, g: _Geometry, v: int) -> np.ndarray:
    """The a0 grid plus the two actions that extend the node's boundary edges."""
    en, ep = points[g.nxt[v]] - points[v], points[g.prv[v]] - points[v]
    half = 0.5 * float(_sweep(en, ep))
    ext = np.array([half - np.pi, np.pi - half]) / (half * STEER_ETA)
    return np.concatenate([np.linspace(-1.0, 1.0, N_STEER), ext[np.abs(ext) <= 1.0]])


def _split_geometry(points, loop, vertex, size, used, corner):
    points, (loop,) = _inputs(points, [loop], size)
    g = _geometry(points, [loop], size, used, corner)
    if not 0 <= vertex < len(points) or g.loop_of[vertex] != 0:
        raise OptionError(f"vertex {vertex} is not a node of the loop")
    return points, g


def reflex_split_candidates(
    points,
    loop,
    vertex: int,
    size: float,
    *,
    corner=None,
    used=None,
    reflex_angle: float = REFLEX_ANGLE,
    check_all: bool = False,
) -> list[Split]:
    """Score the single-ray splits of a simply connected block from one of its nodes.

    The actions are ``N_STEER`` steering values a0 in [-1, 1] and the two that extend the
    node's boundary edges (at a 270-degree corner they split it into 90 and 180 degrees). The
    ray's first hit snaps to the nearer free node w of the segment hit. Terms: orthogonality
    (the four angles the cut leaves, near a multiple of 90 degrees; the largest weight),
    balance of the two parts' perimeters, progress (the reflex nodes, above ``reflex_angle``,
    the cut removes) and a penalty for ending near a CAD vertex. Every candidate comes back,
    best first; the new blocks' inscribed radii are checked best-first until one candidate is
    valid (all of them with ``check_all``).

    Args:
        points: ``(n, 2)`` float node coordinates.
        loop: the block's counter-clockwise loop (node indices).
        vertex: the node (an index into points, on the loop) to split from.
        size: the element length h.
        corner, used: as in `hole_cut_candidates`.
        reflex_angle: the interior angle above which a node counts as reflex.
        check_all: check every candidate's new blocks.
    """
    points, g = _split_geometry(points, loop, vertex, size, used, corner)
    v = int(vertex)
    return _splits(points, g, v, _steering(points, g, v), reflex_angle, check_all=check_all)


def evaluate_split(
    points,
    loop,
    vertex: int,
    size: float,
    a0: float,
    *,
    corner=None,
    used=None,
    reflex_angle: float = REFLEX_ANGLE,
) -> Split:
    """Score one steering action ``a0`` (an agent's) from ``vertex``, checked fully."""
    points, g = _split_geometry(points, loop, vertex, size, used, corner)
    return _splits(points, g, int(vertex), np.array([float(a0)]), reflex_angle, check_all=True)[0]


def choose_split(candidates: Sequence[Split]) -> Split | None:
    """The geometric chooser: the valid candidate of highest score (None when none is valid)."""
    valid = [c for c in candidates if c.valid]
    return max(valid, key=lambda c: c.score) if valid else None


def apply_cuts(points, loops, cuts: Sequence[Cut]) -> list[Block]:
    """Cut a block along cuts between its nodes: the blocks it falls into.

    Index surgery, exact: walking the loops with the region on the left, a node that ends a cut
    turns onto the cut (the cut lies inside the interior angle there) and the walk goes on along
    the loop from the cut's other end. The walks are the new boundaries: counter-clockwise ones
    are the blocks' outer loops, clockwise ones their holes (a hole goes to the smallest outer
    loop around it). The cuts must be valid (inside the block, not crossing): not checked here.

    Args:
        points: ``(n, 2)`` float node coordinates.
        loops: the block's loops (outer counter-clockwise, holes clockwise), node indices.
        cuts: ``(a, b)`` node pairs; a node ends one cut at most.

    Returns:
        Per block its loops, outer first.

    Raises:
        GeometryError: a node ends two cuts or is not on the block, or a cut separates nothing
            (a slit: a cut to a hole that no other cut reaches).
    """
    points = np.asarray(points, dtype=np.float64)
    loops = [np.asarray(lp, dtype=np.int64) for lp in loops]
    partner: dict[int, int] = {}
    for a, b in cuts:
        a, b = int(a), int(b)
        if a == b or a in partner or b in partner:
            raise GeometryError(f"cut ({a}, {b}): a node may end one cut only")
        partner[a], partner[b] = b, a
    is_end, on_block = np.zeros(len(points), bool), np.zeros(len(points), bool)
    is_end[list(partner)] = True
    for lp in loops:
        on_block[lp] = True
    if not on_block[is_end].all():
        raise GeometryError("a cut ends at a node that is not on the block")
    cycles: list[np.ndarray] = []
    arcs: dict[int, np.ndarray] = {}  # from a node that ends a cut to the next one, inclusive
    for lp in loops:
        ks = np.flatnonzero(is_end[lp]).tolist()
        if not ks:
            cycles.append(lp)
        for a, b in zip(ks, ks[1:] + ks[:1]):
            arcs[int(lp[a])] = lp[a : b + 1] if b > a else np.concatenate([lp[a:], lp[: b + 1]])
    n_plain = len(cycles)
    cycle_of: dict[int, int] = {}
    for s in arcs:
        parts, cur = [], s
        while cur not in cycle_of:
            cycle_of[cur] = len(cycles)
            parts.append(arcs[cur])
            cur = partner[int(parts[-1][-1])]
        if parts:
            if cur != s:
                raise GeometryError("the cuts do not close into boundaries")
            cycles.append(np.concatenate(parts))
    if any(cycle_of[a] == cycle_of[b] for a, b in partner.items()):
        raise GeometryError("a cut separates nothing (a slit into a hole or from a loop)")
    # an uncut loop keeps its orientation: only the first (the outer loop) is an outer one
    area = np.array(
        [
            signed_area(points[c]) if k >= n_plain or c is loops[0] else -1.0
            for k, c in enumerate(cycles)
        ]
    )
    outer = np.flatnonzero(area > 0)
    if not len(outer):
        raise GeometryError("no counter-clockwise loop: the outer loop must come first")
    blocks = {int(k): [cycles[k]] for k in outer}
    holes = np.flatnonzero(area <= 0)
    if len(outer) == 1:
        blocks[int(outer[0])].extend(cycles[k] for k in holes)
    elif len(holes):
        # a point on each hole's own boundary (an edge that is not a cut) lies in its block only
        mids = []
        for k in holes:
            c = cycles[k].tolist()
            e = next(m for m in range(len(c)) if partner.get(c[m]) != c[m - len(c) + 1])
            mids.append(0.5 * (points[c[e]] + points[c[e - len(c) + 1]]))
        mids = np.array(mids)
        inside = np.array(
            [
                shapely.contains_xy(shapely.Polygon(points[cycles[o]]), mids[:, 0], mids[:, 1])
                for o in outer
            ]
        )
        if not inside.any(axis=0).all():
            raise GeometryError("a hole lies in no block")
        pick = np.argmin(np.where(inside, area[outer][:, None], np.inf), axis=0)
        for k, o in zip(holes, outer[pick]):
            blocks[int(o)].append(cycles[k])
    return [tuple(blocks[int(k)]) for k in outer]


def _cut_holes(points, blocks, kinds, size, used, corner, cuts, chooser: HoleChooser) -> None:
    """The hole stage, in place: largest hole first, until no hole left has a valid cut."""
    ident, fresh = list(range(len(blocks))), len(blocks)
    failed: set[tuple[int, int]] = set()  # (block, hole's least node) with no valid cut
    area: dict[tuple[int, int], float] = {}
    seen = used.view()
    seen.setflags(write=False)  # the chooser's view; the stage marks the cut's ends itself
    while (target := next_hole(points, blocks, ident, failed, area)) is not None:
        b, hi, key = target
        cut = chooser(points, blocks[b], hi, size, used=seen, corner=corner)
        if cut is None:
            failed.add(key)
            continue
        if not (cut.valid and cut.hole == hi):
            raise OptionError(f"the hole chooser gave a cut that is not a valid cut of hole {hi}")
        children = apply_cuts(points, blocks[b], cut.cuts)
        blocks[b : b + 1] = children
        kinds[b : b + 1] = ["hole cut"] * len(children)
        ident[b : b + 1] = range(fresh, fresh + len(children))
        fresh += len(children)
        for end in cut.cuts:
            used[list(end)] = True
            cuts.append(end)


def _smooth_nodes(points, loops, corner) -> np.ndarray:
    """``(n,)`` bool: the nodes that lie on a sampled curve of the input (see ``SMOOTH_RATIO``)."""
    smooth = np.zeros(len(points), bool)
    for lp in loops:
        turn = interior_angles(points[lp]) - np.pi
        beside = np.minimum(np.roll(turn, 1), np.roll(turn, -1))
        smooth[lp] = (turn > 0) & (beside >= SMOOTH_RATIO * turn)
    return smooth if corner is None else smooth & ~np.asarray(corner, bool)


def _best_split(points, block, size, used, corner, reflex_angle, smooth) -> Split | None:
    """The chosen split of a block, from the most reflex node of its outer loop that has one
    (a block with holes: those no hole cut was found for; the split keeps clear of them)."""
    loop = block[0]
    ang = interior_angles(points[loop])
    cand = np.flatnonzero((ang > reflex_angle) & ~used[loop] & ~smooth[loop])
    if not len(cand):
        return None
    g = _geometry(points, block, size, used, corner)
    for k in cand[np.argsort(-ang[cand], kind="stable")]:
        v = int(loop[k])
        splits = _splits(points, g, v, _steering(points, g, v), reflex_angle, check_all=False)
        if (sp := choose_split(splits)) is not None:
            return sp
    return None


def decompose(
    points,
    loops,
    size: float,
    *,
    holes: bool = True,
    reflex: bool = True,
    reflex_angle: float = REFLEX_ANGLE,
    corner=None,
    hole_chooser: HoleChooser | None = None,
) -> Decomposition:
    """Cut a region into blocks: hole cuts first, then reflex splits.

    Args:
        points: ``(n, 2)`` float node coordinates (boundary nodes about ``size`` apart).
        loops: outer loop counter-clockwise, holes clockwise, as node indices (as
            `dmsh_cad.planar.prepare_region` returns them).
        size: the element length h.
        holes: cut the holes away (dual-ray cuts, largest hole first).
        reflex: split the blocks at outer-loop nodes above ``reflex_angle`` (nodes on a
            sampled curve of the input excepted, see ``SMOOTH_RATIO``).
        reflex_angle: interior angle (radians, in (pi, 2 pi)) above which a node is split.
        corner: optional ``(n,)`` bool, the nodes that are CAD vertices: cuts may end on them
            but avoid ending within ``CORNER_NEAR`` h of one.
        hole_chooser: what chooses each hole's cut (a :data:`HoleChooser`; None: the
            geometric chooser, :func:`geometric_hole_cut`). The reflex splits are always the
            geometric chooser's.

    Returns:
        The cuts in the order made and the blocks. A hole, or a reflex node, without a valid
        cut stays as it is.

    Raises:
        GeometryError: points not a finite ``(n, 2)`` array, a loop out of range or wound the
            wrong way.
        OptionError: size not positive, reflex_angle outside (pi, 2 pi), corner misshapen, or
            a hole chooser that gave an invalid cut.
    """
    points, loops = _inputs(points, loops, size)
    if not np.pi < reflex_angle < 2 * np.pi:
        raise OptionError(f"reflex_angle must lie in (pi, 2 pi), got {reflex_angle!r}")
    used = np.zeros(len(points), bool)
    _geometry(points, loops, size, used, corner)  # checks the loops and corner
    if signed_area(points[loops[0]]) <= 0 or any(signed_area(points[lp]) >= 0 for lp in loops[1:]):
        raise GeometryError("the outer loop must be counter-clockwise and the holes clockwise")
    blocks: list[Block] = [tuple(loops)]
    kinds, cuts = ["whole"], []
    if holes:
        chooser = geometric_hole_cut if hole_chooser is None else hole_chooser
        _cut_holes(points, blocks, kinds, size, used, corner, cuts, chooser)
    if reflex:
        smooth = _smooth_nodes(points, loops, corner)
        done: list[tuple[Block, str]] = []
        for blk, kind in zip(blocks, kinds):
            stack = [(blk, kind)]
            while stack:  # each split uses two nodes: at most n / 2 of them
                blk, kind = stack.pop()
                sp = _best_split(points, blk, size, used, corner, reflex_angle, smooth)
                if sp is None:
                    done.append((blk, kind))
                    continue
                used[list(sp.cut)] = True
                cuts.append(sp.cut)
                stack.extend((c, "split") for c in reversed(apply_cuts(points, blk, [sp.cut])))
        blocks, kinds = [d[0] for d in done], [d[1] for d in done]
    return Decomposition(cuts=tuple(cuts), blocks=tuple(blocks), kinds=tuple(kinds))
