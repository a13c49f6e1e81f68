"""Holed planar domains for the hole-decomposition environment (paper section 5).

* :class:`HoledDomain` — a region by its boundary nodes: the loops (outer counter-clockwise,
  holes clockwise) index ``points``, ``size`` is the element length h the cut rules are
  measured in. What ``HoleEnv.reset(options={"domain": ...})`` takes.
* :func:`generated_domain` — one random holed domain drawn from a numpy ``Generator``: an
  outer loop from :data:`OUTER_KINDS` (rectangles to concave and curved outlines) with one to
  :data:`MAX_HOLES` holes from :data:`HOLE_KINDS`, of varied sizes (log-uniform), placed
  anywhere, near a wall or near another hole. No hole comes nearer than :data:`MIN_GAP` h to
  the outer loop or to another hole (checked with shapely, and again on the resampled nodes).
  The loops are resampled at about h and the total node count made even exactly as the
  planar pipeline does it (:func:`dmsh_cad.planar.prepare_region`, the function
  ``mesh_polygon(outer, holes, size=h)`` calls), so the pipeline sees the same nodes.
* :func:`save_domains` / :func:`load_domains` — domains in one ``.npz`` (what
  ``python -m agents.dump_blocks`` writes for the holed faces of a STEP model).

The generator draws from nothing but the ``Generator`` it is given: one seed, one domain.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity
from shapely.ops import nearest_points

from agents.geometry.loops import signed_area

__all__ = [
    "HoledDomain",
    "OUTER_KINDS",
    "HOLE_KINDS",
    "MAX_HOLES",
    "MIN_GAP",
    "holed_domain",
    "generated_domain",
    "generated_domains",
    "save_domains",
    "load_domains",
    "load_meta",
]

OUTER_KINDS = ("rectangle", "L", "U", "rounded", "star", "curved")
"""Outer loops: a rectangle, an L, a U (a notch in one side), a rounded rectangle, a random
star-shaped polygon with sharp corners, a smooth curved blob."""
HOLE_KINDS = ("circle", "slot", "polygon", "L", "U")
"""Holes: a circle, a slot (stadium), a convex polygon of 3 to 6 sides, an L and a U."""
MAX_HOLES = 8
MIN_GAP = 1.0
"""Least distance (in h) between a hole and the outer loop or another hole: a cut is at least
one element long (``dmsh_cad.decompose.MIN_CUT_LENGTH``), so a hole nearer than that to every
other loop could not be cut at all."""
NEAR_GAP = (1.0, 2.5)
"""Range (in h) of the gap of a hole placed near a wall or near another hole."""
SPAN_OVER_H = (24.0, 48.0)
"""The outer loop spans about 1; h is drawn so that it is this many elements across."""
_PLACEMENTS = ("free", "wall", "hole")
_R_MIN = {"circle": 1.2, "slot": 1.6, "polygon": 1.6, "L": 2.2, "U": 4.0}
"""Least half-extent (in h) of each hole kind: every part of the hole (an L's arm, a slot's
width, the notch inside a U) is then at least about one element across."""
_R_MAX = 0.22
"""Largest half-extent of a hole, as a share of the outer loop's smaller extent."""
_TRIES = 60  # placements tried per hole


@dataclass(frozen=True, eq=False)
class HoledDomain:
    """A planar region given by its boundary nodes.

    Attributes:
        points: ``(n, 2)`` float64 node coordinates (read-only).
        loops: index arrays into ``points`` (``int64``, read-only): the outer loop
            counter-clockwise first, then the holes clockwise.
        size: the element length h (boundary nodes are about h apart).
        name: where it comes from (``"<outer>/<hole>+<hole>..."`` for a generated one,
            ``"<model>:face<k>"`` for a dumped one).
        corner: optional ``(n,)`` bool, the nodes that are CAD vertices (dumped faces).
    """

    points: np.ndarray
    loops: tuple[np.ndarray, ...]
    size: float
    name: str = ""
    corner: np.ndarray | None = None

    def __post_init__(self):
        pts = np.array(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or not np.isfinite(pts).all():
            raise ValueError(f"points must be a finite (n, 2) array, got shape {pts.shape}")
        loops = tuple(np.array(lp, dtype=np.int64).reshape(-1) for lp in self.loops)
        if not loops:
            raise ValueError("a domain needs an outer loop")
        for i, lp in enumerate(loops):
            if len(lp) < 3 or lp.min() < 0 or lp.max() >= len(pts):
                raise ValueError(f"loop {i} needs at least 3 node indices within the points")
        if signed_area(pts[loops[0]]) <= 0 or any(signed_area(pts[lp]) >= 0 for lp in loops[1:]):
            raise ValueError("the outer loop must be counter-clockwise and the holes clockwise")
        size = float(self.size)
        if not (np.isfinite(size) and size > 0):
            raise ValueError(f"size must be a positive number, got {self.size!r}")
        corner = None
        if self.corner is not None:
            corner = np.array(self.corner, dtype=bool).reshape(-1)
            if corner.shape != (len(pts),):
                raise ValueError(f"corner must be ({len(pts)},) bool, got shape {corner.shape}")
            corner.setflags(write=False)
        pts.setflags(write=False)
        for lp in loops:
            lp.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "loops", loops)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "name", str(self.name))
        object.__setattr__(self, "corner", corner)

    @property
    def n_holes(self) -> int:
        return len(self.loops) - 1

    @property
    def n_nodes(self) -> int:
        """The boundary node total (even for every domain the pipeline can mesh)."""
        return int(sum(len(lp) for lp in self.loops))

    def polygon(self) -> shapely.Polygon:
        """The region as a shapely polygon (holes as interiors)."""
        return shapely.Polygon(
            self.points[self.loops[0]], [self.points[lp] for lp in self.loops[1:]]
        )


def holed_domain(outer, holes: Sequence, size: float, name: str = "") -> HoledDomain:
    """A domain from corner or dense polylines: resampled at about ``size`` with an even node
    total, as the planar pipeline prepares a region (:func:`dmsh_cad.planar.prepare_region`).

    Raises:
        dmsh_cad.GeometryError: a self-intersecting loop, a hole outside the outer loop or
            touching another hole.
    """
    from dmsh_cad.planar import prepare_region  # the pipeline's resampling and parity rule

    points, loops = prepare_region(outer, list(holes), size=size)
    return HoledDomain(points, tuple(loops), size, name)


# -- shapes -----------------------------------------------------------------------------------
def _arc_step(h: float) -> float:
    return 0.25 * h  # curves are given densely; the resampling keeps them (no corners on them)


def _outer(rng: np.random.Generator, kind: str, h: float) -> np.ndarray:
    """An outer loop of about unit span (corners, or a dense polyline for curves)."""
    if kind == "rectangle":
        b = rng.uniform(0.45, 1.0)
        return np.array([(0, 0), (1, 0), (1, b), (0, b)], dtype=float)
    if kind == "L":
        b, u, v = rng.uniform(0.7, 1.0), rng.uniform(0.4, 0.65), rng.uniform(0.4, 0.65)
        return np.array([(0, 0), (1, 0), (1, v * b), (u, v * b), (u, b), (0, b)], dtype=float)
    if kind == "U":
        b, w = rng.uniform(0.6, 1.0), rng.uniform(0.25, 0.45)
        d, x0 = rng.uniform(0.3, 0.6) * b, rng.uniform(0.15, 0.85 - w)
        return np.array(
            [(0, 0), (1, 0), (1, b), (x0 + w, b), (x0 + w, b - d), (x0, b - d), (x0, b), (0, b)],
            dtype=float,
        )
    if kind == "rounded":
        b = rng.uniform(0.45, 1.0)
        r = rng.uniform(0.08, 0.45) * b
        segs = max(4, int(np.ceil(0.5 * np.pi * r / _arc_step(h))))
        ring = shapely.box(r, r, 1 - r, b - r).buffer(r, quad_segs=segs).exterior
        return np.asarray(ring.coords)[:-1]
    if kind == "star":
        m = int(rng.integers(5, 11))
        t = 2 * np.pi * (np.arange(m) + rng.uniform(-0.3, 0.3, m)) / m + rng.uniform(0, 2 * np.pi)
        r = 0.5 * rng.uniform(0.55, 1.0, m)
        return np.column_stack([r * np.cos(t), r * np.sin(t)])
    if kind == "curved":
        n = int(np.ceil(np.pi / _arc_step(h)))
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        r = np.ones(n)
        for k in (2, 3, 4):
            r += rng.uniform(0.0, 0.12) * np.sin(k * t + rng.uniform(0, 2 * np.pi))
        return np.column_stack([0.5 * r * np.cos(t), 0.5 * r * np.sin(t)])
    raise ValueError(f"unknown outer kind {kind!r}")


def _hole(rng: np.random.Generator, kind: str, r: float, h: float) -> shapely.Polygon:
    """A hole of half-extent ``r`` centred at the origin, turned at random."""
    step = _arc_step(h)
    if kind == "circle":
        n = max(16, int(np.ceil(2 * np.pi * r / step)))
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        poly = shapely.Polygon(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    elif kind == "slot":
        w = max(rng.uniform(0.35, 0.6) * r, 1.0 * h)
        segs = max(4, int(np.ceil(0.5 * np.pi * w / step)))
        poly = shapely.LineString([(w - r, 0.0), (r - w, 0.0)]).buffer(w, quad_segs=segs)
    elif kind == "polygon":
        k = int(rng.integers(3, 7))
        t = 2 * np.pi * (np.arange(k) + rng.uniform(-0.15, 0.15, k)) / k
        poly = shapely.Polygon(np.column_stack([r * np.cos(t), r * np.sin(t)]))
    elif kind == "L":
        t = rng.uniform(0.35, 0.55) * 2 * r
        poly = shapely.Polygon(
            [(-r, -r), (r, -r), (r, -r + t), (-r + t, -r + t), (-r + t, r), (-r, r)]
        )
    elif kind == "U":
        t = rng.uniform(0.25, 0.35) * 2 * r
        poly = shapely.Polygon(
            [
                (-r, -r),
                (r, -r),
                (r, r),
                (r - t, r),
                (r - t, -r + t),
                (-r + t, -r + t),
                (-r + t, r),
                (-r, r),
            ]
        )
    else:
        raise ValueError(f"unknown hole kind {kind!r}")
    return shapely.affinity.rotate(poly, rng.uniform(0, 360.0), origin=(0, 0))


def _moved_to_gap(poly: shapely.Polygon, target, gap: float) -> shapely.Polygon:
    """``poly`` moved straight toward ``target`` (or away) until their distance is ``gap``."""
    for _ in range(2):
        a, b = nearest_points(poly, target)
        v = np.array([b.x - a.x, b.y - a.y])
        d = float(np.linalg.norm(v))
        if d <= 0.0:
            return poly
        shift = v * (d - gap) / d
        poly = shapely.affinity.translate(poly, float(shift[0]), float(shift[1]))
    return poly


def _place_holes(rng, region: shapely.Polygon, n_holes: int, h: float):
    """Up to ``n_holes`` holes in ``region``, each at least ``MIN_GAP`` h from every other
    loop: ``(polygons, kinds)``."""
    gap = MIN_GAP * h
    room = region.buffer(-gap)  # where a hole may lie
    shapely.prepare(room)
    lo, hi = np.array(room.bounds[:2]), np.array(room.bounds[2:])
    x0, y0, x1, y1 = region.bounds
    r_max = _R_MAX * min(x1 - x0, y1 - y0)
    placed: list[shapely.Polygon] = []
    kinds: list[str] = []
    for _ in range(n_holes):
        for _try in range(_TRIES):
            kind = HOLE_KINDS[int(rng.integers(len(HOLE_KINDS)))]
            r_min = _R_MIN[kind] * h
            if r_min >= r_max:
                kind, r_min = "circle", _R_MIN["circle"] * h
            if r_min >= r_max:
                break
            r = float(np.exp(rng.uniform(np.log(r_min), np.log(r_max))))
            centre = lo + rng.uniform(0, 1, 2) * (hi - lo)
            poly = shapely.affinity.translate(_hole(rng, kind, r, h), *centre)
            how = _PLACEMENTS[int(rng.integers(3 if placed else 2))]
            if how == "wall":
                poly = _moved_to_gap(poly, region.exterior, rng.uniform(*NEAR_GAP) * h)
            elif how == "hole":
                other = placed[int(rng.integers(len(placed)))]
                poly = _moved_to_gap(poly, other, rng.uniform(*NEAR_GAP) * h)
            if room.contains(poly) and all(poly.distance(p) >= gap for p in placed):
                placed.append(poly)
                kinds.append(kind)
                break
    return placed, kinds


def _too_close(domain: HoledDomain, gap: float) -> bool:
    """Whether, on the resampled nodes, two loops come nearer than ``gap`` or a hole is not
    inside the outer loop."""
    rings = [shapely.LinearRing(domain.points[lp]) for lp in domain.loops]
    outer = shapely.Polygon(rings[0])
    for i in range(1, len(rings)):
        if not outer.contains(shapely.Polygon(rings[i])) or rings[i].distance(rings[0]) < gap:
            return True
        if any(rings[i].distance(rings[j]) < gap for j in range(1, i)):
            return True
    return False


def generated_domain(rng: np.random.Generator, n_holes: int | None = None) -> HoledDomain:
    """One random holed domain (see the module docstring).

    Args:
        rng: the only source of randomness.
        n_holes: the number of holes wanted (default: 1 to :data:`MAX_HOLES`, uniform); a
            crowded outline may take fewer, never none.
    """
    from dmsh_cad.errors import GeometryError

    while True:
        h = 1.0 / rng.uniform(*SPAN_OVER_H)
        kind = OUTER_KINDS[int(rng.integers(len(OUTER_KINDS)))]
        outer = _outer(rng, kind, h)
        region = shapely.Polygon(outer)
        if not region.is_valid:
            continue
        want = int(rng.integers(1, MAX_HOLES + 1)) if n_holes is None else int(n_holes)
        holes, kinds = _place_holes(rng, region, want, h)
        if not holes:
            continue
        loops = [outer] + [np.asarray(p.exterior.coords)[:-1] for p in holes]
        if rng.uniform() < 0.5:  # half of them turned: CAD faces are not all axis-aligned
            c, s = np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)
            rot = np.array([[c, -s], [s, c]])
            loops = [lp @ rot.T for lp in loops]
        try:
            d = holed_domain(loops[0], loops[1:], h, f"{kind}/{'+'.join(kinds)}")
        except GeometryError:
            continue
        # chords of a convex curve lie inside it: the gaps shrink a little on the nodes
        if _too_close(d, 0.9 * MIN_GAP * h):
            continue
        return d


def generated_domains(seed: int, count: int, n_holes: int | None = None) -> list[HoledDomain]:
    """``count`` domains drawn one after another from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return [generated_domain(rng, n_holes) for _ in range(count)]


# -- files ------------------------------------------------------------------------------------
def save_domains(path, domains: Sequence[HoledDomain], **meta: str) -> None:
    """Write domains to one ``.npz`` (no pickles): flat arrays with offsets, and ``meta`` as
    string entries (``source``, ``size``, ...)."""
    domains = list(domains)
    pts = [d.points for d in domains]
    point_start = np.cumsum([0] + [len(p) for p in pts])
    loops = [lp for d in domains for lp in d.loops]
    arrays = {
        "points": np.concatenate(pts) if pts else np.zeros((0, 2)),
        "point_start": point_start.astype(np.int64),
        "loop_nodes": np.concatenate(loops) if loops else np.zeros(0, np.int64),
        "loop_start": np.cumsum([0] + [len(lp) for lp in loops]).astype(np.int64),
        "domain_loops": np.cumsum([0] + [len(d.loops) for d in domains]).astype(np.int64),
        "size": np.array([d.size for d in domains], dtype=np.float64),
        "name": np.array([d.name for d in domains], dtype=str),
        "has_corner": np.array([d.corner is not None for d in domains], dtype=bool),
        "corner": np.concatenate(
            [d.corner if d.corner is not None else np.zeros(len(d.points), bool) for d in domains]
        )
        if domains
        else np.zeros(0, bool),
    }
    for key, value in meta.items():
        arrays[f"meta_{key}"] = np.array(str(value))
    np.savez_compressed(Path(path), **arrays)


def load_domains(path) -> list[HoledDomain]:
    """The domains :func:`save_domains` wrote (``python -m agents.dump_blocks`` output)."""
    with np.load(Path(path), allow_pickle=False) as z:
        ps, ls, dl = z["point_start"], z["loop_start"], z["domain_loops"]
        out = []
        for k in range(len(z["size"])):
            loops = [z["loop_nodes"][ls[j] : ls[j + 1]] for j in range(dl[k], dl[k + 1])]
            corner = z["corner"][ps[k] : ps[k + 1]] if z["has_corner"][k] else None
            out.append(
                HoledDomain(
                    z["points"][ps[k] : ps[k + 1]],
                    tuple(loops),
                    float(z["size"][k]),
                    str(z["name"][k]),
                    corner,
                )
            )
    return out


def load_meta(path) -> dict[str, str]:
    """The ``meta`` strings :func:`save_domains` wrote."""
    with np.load(Path(path), allow_pickle=False) as z:
        return {k[5:]: str(z[k]) for k in z.files if k.startswith("meta_")}
