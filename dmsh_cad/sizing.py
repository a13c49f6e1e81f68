"""Sizing: a segment count per B-rep edge from a global size, curvature and short features."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from occ_bridge.model import BRepModel

from .errors import OptionError

__all__ = ["LocalSizes", "resolve_sizes", "default_size", "edge_segments", "match_strip_sides", "node_fractions", "wire_minimum"]

#: a full circle's segments where nothing else is asked (one segment turns by 22.5 degrees)
SEGMENTS_PER_CIRCLE = 16


@dataclass(frozen=True)
class LocalSizes:
    """The sizes asked for beyond one global size (:func:`edge_segments`).

    The size at a point of an edge is the most specific of: the edge's own size (``edges``),
    the smallest size of the faces it bounds (``faces``), the size field there (``field``) and
    the global size; then at most what ``segments_per_circle`` allows on a curved edge and 1.5
    times the local thickness; then clipped to ``[min_size, max_size]``. Each face spreads its
    edges' sizes over itself, growing by ``growth`` per unit of distance.

    Attributes:
        min_size: the smallest size anywhere (default: the global size / 20).
        max_size: the largest size anywhere (default: none).
        segments_per_circle: segments of a full circle at most (curvature: a segment turns by
            at most ``2 pi / segments_per_circle``).
        faces: face index -> size on its edges.
        edges: edge index -> size on it.
        field: ``field(xyz) -> sizes``: ``(N, 3)`` points on edges in, ``(N,)`` sizes out.
        growth: how fast sizes may grow with distance (0.3: by 0.3 per unit of length).
    """

    min_size: float | None = None
    max_size: float | None = None
    segments_per_circle: float = SEGMENTS_PER_CIRCLE
    faces: Mapping[int, float] = field(default_factory=dict)
    edges: Mapping[int, float] = field(default_factory=dict)
    field: Callable[[np.ndarray], np.ndarray] | None = None
    growth: float = 0.3

    def __post_init__(self) -> None:
        for name in ("min_size", "max_size"):
            v = getattr(self, name)
            if v is not None and not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise OptionError(f"{name} must be a positive number, got {v!r}")
        if self.min_size is not None and self.max_size is not None and self.min_size > self.max_size:
            raise OptionError(f"min_size {self.min_size} is above max_size {self.max_size}")
        spc = self.segments_per_circle
        if not (isinstance(spc, (int, float)) and np.isfinite(spc) and spc >= 3):
            raise OptionError(f"segments_per_circle must be a number of at least 3, got {spc!r}")
        if not (isinstance(self.growth, (int, float)) and np.isfinite(self.growth) and self.growth >= 0):
            raise OptionError(f"growth must be 0 or more, got {self.growth!r}")
        for what, sizes in (("face", self.faces), ("edge", self.edges)):
            for k, v in sizes.items():
                if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                    raise OptionError(f"the size of {what} {k!r} must be a positive number, got {v!r}")
        if self.field is not None and not callable(self.field):
            raise OptionError(f"size_field must be callable as field(xyz) -> sizes, got {type(self.field).__name__}")

    def check_indices(self, model: BRepModel) -> None:
        """OptionError naming a face or edge index the model does not have."""
        for what, sizes, n in (("face", self.faces, len(model.faces)), ("edge", self.edges, len(model.edges))):
            for k in sizes:
                if not (isinstance(k, (int, np.integer)) and 0 <= k < n):
                    raise OptionError(f"no {what} {k!r}: the model has {what}s 0 to {n - 1}")

    def base(self, model: BRepModel, edge: int, xyz: np.ndarray, size: float) -> np.ndarray:
        """The size asked for at the points ``xyz`` of ``edge`` before curvature, thickness and
        the clip: ``(N,)``."""
        if edge in self.edges:
            return np.full(len(xyz), float(self.edges[edge]))
        fs = [self.faces[f] for f in model.edges[edge].faces if f in self.faces]
        if fs:
            return np.full(len(xyz), float(min(fs)))
        if self.field is None:
            return np.full(len(xyz), float(size))
        return field_sizes(self.field, xyz)


def resolve_sizes(
    model: BRepModel,
    size: float,
    *,
    min_size: float | None = None,
    max_size: float | None = None,
    segments_per_circle: float | None = None,
    face_sizes: Mapping[int | str, float] | None = None,
    edge_sizes: Mapping[int, float] | None = None,
    size_field: Callable[[np.ndarray], np.ndarray] | None = None,
) -> LocalSizes | None:
    """The :class:`LocalSizes` of ``mesh_step``'s keywords for ``model`` (None where none is
    given): ``face_sizes`` keys that are names become the faces of that name and of the bodies
    of that name (:attr:`occ_bridge.BRepModel.names`; the smallest size wins where they
    overlap), the field is bound to the model (:func:`dmsh_cad.fields.bind`). OptionError for
    a name the model does not have, naming those it has."""
    given = (min_size, max_size, segments_per_circle, face_sizes, edge_sizes, size_field)
    if all(v is None for v in given):
        return None
    faces: dict[int, float] = {}
    for key, h in dict(face_sizes or {}).items():
        for f in _faces_of(model, key):
            faces[f] = min(faces.get(f, np.inf), h) if isinstance(h, (int, float)) else h
    for k in dict(edge_sizes or {}):
        if isinstance(k, str):
            raise OptionError(f"edge sizes are given by edge index (dmsh-cad info lists them), got {k!r}")
    if size_field is not None:
        from .fields import bind

        if not callable(size_field):
            raise OptionError(f"size_field must be callable as field(xyz) -> sizes, got {type(size_field).__name__}")
        size_field = bind(size_field, model, size)
    local = LocalSizes(
        min_size=min_size,
        max_size=max_size,
        segments_per_circle=SEGMENTS_PER_CIRCLE if segments_per_circle is None else segments_per_circle,
        faces=faces,
        edges=dict(edge_sizes or {}),
        field=size_field,
    )
    local.check_indices(model)
    return local


def _faces_of(model: BRepModel, key: int | str) -> tuple[int, ...]:
    """The face indices a ``face_sizes`` key means: an index as it is, a name the faces and
    bodies of that name."""
    if not isinstance(key, str):
        return (key,)
    names = model.names
    faces = {f for f, n in names.faces.items() if n == key} | set(names.bodies.get(key, ()))
    if not faces:
        known = sorted(set(names.faces.values()) | set(names.bodies))
        shown = ", ".join(repr(n) for n in known[:20]) + (", ..." if len(known) > 20 else "")
        raise OptionError(f"no face or body named {key!r} (known: {shown or 'none: the model has no names'})")
    return tuple(sorted(faces))


def field_sizes(fn: Callable[[np.ndarray], np.ndarray], xyz: np.ndarray) -> np.ndarray:
    """``fn(xyz)`` as ``(N,)`` float64, checked: OptionError where it is not one positive
    finite size per point (a size field's error is the caller's, said in one line)."""
    try:
        h = np.asarray(fn(np.asarray(xyz, dtype=np.float64)), dtype=np.float64)
    except OptionError:
        raise
    except Exception as exc:  # the user's function: its failure is named, not swallowed
        raise OptionError(f"size_field failed on {len(xyz)} points: {type(exc).__name__}: {exc}") from exc
    if h.shape == ():
        h = np.full(len(xyz), float(h))
    if h.shape != (len(xyz),):
        raise OptionError(f"size_field returned shape {h.shape} for {len(xyz)} points: it must return one size per point, (N,)")
    bad = ~(np.isfinite(h) & (h > 0))
    if bad.any():
        raise OptionError(f"size_field returned {int(bad.sum())} sizes that are not positive finite numbers (first at {xyz[np.argmax(bad)].tolist()}: {h[np.argmax(bad)]})")
    return h


def default_size(model: BRepModel) -> float:
    """The global target edge length when the user gives none: 1/25 of the bounding diagonal."""
    return model.diagonal / 25.0


def _edge_samples(model: BRepModel, size: float) -> dict[int, np.ndarray]:
    """3D points along each non-degenerate edge, about four per ``size``, 8 to 256 of them."""
    import occ_bridge as ob

    pts = {}
    for e in model.edges:
        if not e.degenerate and e.length > 0:
            k = int(np.clip(np.ceil(4 * e.length / size), 8, 256))
            pts[e.index] = ob.sample_edge(model, e.index, k)[1]
    return pts


def _thickness(model: BRepModel, pts: dict[int, np.ndarray], size: float) -> dict[int, np.ndarray]:
    """Local thickness at each sample of each edge: the distance, within any face that uses the
    edge, to the nearest edge of that face that shares no vertex with it (inf where none).
    Sheet edges (:func:`sheet_edge`) are left out: a mapped grid crosses one with a row of long
    quads, so its width must not shrink its long sides (and every face those bound); the layout
    keeps those sides aligned where cuts would skew them (:func:`dmsh_cad.layout.sheet_sides`)."""
    from scipy.spatial import cKDTree

    out = {e: np.full(len(p), np.inf) for e, p in pts.items()}
    for f in model.faces:
        es = sorted({ei for w in f.wires for ei, _ in w if ei in pts})
        if len(es) < 2 or sheet_edge(model, f, size):
            continue
        P = np.concatenate([pts[e] for e in es])
        lab = np.concatenate([np.full(len(pts[e]), e) for e in es])
        tree = cKDTree(P)
        k = min(len(P), 48)
        links = _smooth_links(model, pts, es, size)
        for e in es:
            v = set(model.edges[e].vertices)
            for ends in links:  # in the wire's edge order: a link may join on from the last
                if ends & v:
                    v |= ends
            d, j = tree.query(pts[e], k=k)
            d, j = np.atleast_2d(d), np.atleast_2d(j)
            other = lab[j]
            ok = np.array([[o != e and not (v & set(model.edges[o].vertices)) for o in row] for row in other])
            out[e] = np.minimum(out[e], np.where(ok, d, np.inf).min(axis=1))
    return out


#: an edge shorter than this share of the size, met tangentially at both ends, joins its two
#: neighbours (:func:`_smooth_links`)
SHORT_LINK = 0.25
#: the most a wire may turn where such a short edge meets its neighbours
SMOOTH_TURN = np.deg2rad(20.0)


def _leaving(p: np.ndarray, at: np.ndarray) -> np.ndarray | None:
    """The unit direction polyline ``p`` leaves its end nearer ``at`` in."""
    if len(p) < 2:
        return None
    d = p[1] - p[0] if np.linalg.norm(p[0] - at) <= np.linalg.norm(p[-1] - at) else p[-2] - p[-1]
    n = np.linalg.norm(d)
    return d / n if n > 0 else None


def _smooth_link(pts, short: int, other: int, at: np.ndarray) -> bool:
    """Whether the wire goes straight on (within SMOOTH_TURN) from edge ``other`` into the
    short edge ``short`` at the point ``at``."""
    a, b = _leaving(pts[short], at), _leaving(pts[other], at)
    return a is not None and b is not None and float(a @ b) < -np.cos(SMOOTH_TURN)


def _smooth_links(model: BRepModel, pts, es, size: float) -> list[set[int]]:
    """The two vertices of each short edge of the face's edges ``es`` (shorter than
    ``SHORT_LINK * size``) that the wire crosses without turning at either end, in ``es``
    order: the edges such a link joins meet, in effect, and their nearness is no thickness (two
    fillet arcs on either side of a 0.02 flat). A thin wall's short end turns the wire twice
    by 90 degrees: its sides stay thin."""
    links = []
    for o in es:
        ov = set(model.edges[o].vertices)
        if model.edges[o].length >= SHORT_LINK * size or len(ov) != 2:
            continue
        p = pts[o]
        if all(
            any(_smooth_link(pts, o, n, at) for n in es if n != o and set(model.edges[n].vertices) & ov and _touches(pts[n], at))
            for at in (p[0], p[-1])
        ):
            links.append(ov)
    return links


def _touches(p: np.ndarray, at: np.ndarray, tol: float = 1e-6) -> bool:
    """Whether polyline ``p`` ends within ``tol`` (relative to the coordinates' size) of ``at``."""
    scale = max(1.0, float(np.abs(at).max()))
    return min(np.linalg.norm(p[0] - at), np.linalg.norm(p[-1] - at)) <= tol * scale


def sheet_edge(model: BRepModel, f, size: float) -> bool:
    """Whether face ``f`` is the edge face of a sheet: a strip (:func:`strip_of`) of four edges,
    two long sides facing each other and two short ends, narrower than :data:`SHEET_WIDTH`
    times ``size``, which a mapped grid crosses with one row of long quads. (A wider strip is
    refined by its width as before: that costs at most 1 / (1.5 SHEET_WIDTH) times the nodes
    along it, and keeps its quads near square.)"""
    strip = strip_of(model, f, seams=True)
    return strip is not None and len(strip[0]) == 4 and all(len(c) == 1 for c in strip[4]) and strip[3] < SHEET_WIDTH * size


#: strips narrower than this share of the size are sheet edges (:func:`sheet_edge`)
SHEET_WIDTH = 0.1


def strip_of(model: BRepModel, f, *, seams: bool = False):
    """A strip face: one wire whose edges, once its short edges (shorter than three times its
    mean width ``w = area / (perimeter / 2)``) are taken out, form exactly two chains, the long
    sides. Returns ``(wire, lengths, perimeter, width, chains)`` (chains as positions in
    ``wire``, the wire's non-degenerate edges), or None. With ``seams``, a wire with a seam (a
    band around a cylinder) may be one too."""
    if len(f.wires) != 1:
        return None
    wire = [ei for ei, _ in f.wires[0] if not model.edges[ei].degenerate]
    if len(wire) < 4 or (not seams and any(model.edges[ei].seam for ei in wire)):
        return None
    lengths = np.array([model.edges[ei].length for ei in wire])
    perim = lengths.sum()
    width = f.area / (0.5 * perim) if perim > 0 else 0.0
    if width <= 0:
        return None
    long = lengths > 3.0 * width
    if long.all() or not long.any():
        return None
    # rotate so the wire starts at a short edge, then split the long runs into chains
    k0 = int(np.flatnonzero(~long)[0])
    chains, cur = [], []
    for k in [(k0 + j) % len(wire) for j in range(len(wire))]:
        if long[k]:
            cur.append(k)
        elif cur:
            chains.append(cur)
            cur = []
    if cur:
        chains.append(cur)
    if len(chains) != 2:
        return None
    return wire, lengths, perim, width, chains


def _graded(model: BRepModel, pts: dict[int, np.ndarray], hs: dict[int, np.ndarray], grading: float):
    """Per-sample sizes after spreading them over each face: ``min_j (h_j + grading * d)``."""
    hs = {e: h.copy() for e, h in hs.items()}
    for f in model.faces:
        es = sorted({ei for w in f.wires for ei, _ in w if ei in pts})
        if len(es) < 2:
            continue
        P = np.concatenate([pts[e] for e in es])
        H = np.concatenate([hs[e] for e in es])
        out = np.empty(len(P))
        for s in range(0, len(P), 256):
            d = np.linalg.norm(P[s : s + 256, None, :] - P[None], axis=-1)
            out[s : s + 256] = (H[None] + grading * d).min(axis=1)
        start = 0
        for e in es:
            k = len(pts[e])
            hs[e] = np.minimum(hs[e], out[start : start + k])
            start += k
    return hs


def edge_segments(
    model: BRepModel,
    size: float,
    *,
    chord_angle: float | None = None,
    min_size: float | None = None,
    grading: float | None = None,
    return_spacing: bool = False,
    local: LocalSizes | None = None,
):
    """``(E,)`` segment count per edge, at least 1.

    The size on an edge is the global ``size``, limited by curvature so that one segment turns
    by at most ``chord_angle`` (16 segments per full circle) and, sample by sample, by the local
    thickness of the faces it bounds (a thin strip is not crossed by one long quad), never below
    ``min_size``
    (default ``size / 20``). Each face then spreads its edges' sizes over itself, growing by
    ``grading`` per unit of distance, so a long edge near a small hole is refined where it
    passes the hole; the count is the integral of ``1 / h`` along the edge. Degenerate edges
    get 1.

    With ``return_spacing``, also returns ``{edge: (s, g)}`` for the edges whose size changes
    along them by more than :data:`GRADED_RATIO`: arc-length fractions ``s`` and the fraction
    ``g`` of the integral of ``1 / h`` reached there, so that the nodes can be placed where the
    size asks for them (:func:`node_fractions`) instead of evenly.

    ``local`` (:class:`LocalSizes`) asks for more: sizes per face and edge, a size field, a
    largest size, a curvature rule and growth of its own (the keywords above, where given,
    win over it).
    """
    local = LocalSizes() if local is None else local
    local.check_indices(model)
    chord_angle = 2 * np.pi / local.segments_per_circle if chord_angle is None else chord_angle
    grading = local.growth if grading is None else grading
    min_size = (local.min_size if local.min_size is not None else size / 20.0) if min_size is None else min_size
    max_size = np.inf if local.max_size is None else local.max_size
    pts = _edge_samples(model, min(size, max_size, _smallest_asked(local, size)))
    thick = _thickness(model, pts, size)
    hs = {}
    for e in pts:
        ed = model.edges[e]
        h = local.base(model, e, pts[e], size)
        kmax = float(np.max(ed.curvature)) if len(ed.curvature) else 0.0
        if kmax > 0:
            h = np.minimum(h, chord_angle / kmax)
        hs[e] = np.maximum(np.minimum(np.minimum(h, 1.5 * thick[e]), max_size), min_size)
    if grading:
        hs = _graded(model, pts, hs, grading)
    out = np.ones(len(model.edges), dtype=np.int64)
    spacing = {}
    for e, p in pts.items():
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        hm = np.maximum(0.5 * (hs[e][1:] + hs[e][:-1]), min_size)
        integral = seg / hm
        out[e] = max(1, int(np.ceil(integral.sum() - 1e-6)))
        if hs[e].max() > GRADED_RATIO * hs[e].min() and seg.sum() > 0:
            spacing[e] = (np.r_[0.0, np.cumsum(seg)] / seg.sum(), np.r_[0.0, np.cumsum(integral)] / integral.sum())
    out = wire_minimum(model, out)
    return (out, spacing) if return_spacing else out


def _smallest_asked(local: LocalSizes, size: float) -> float:
    """The smallest explicit size (faces, edges) or ``size``: the edges are sampled finely
    enough for it (a size field is sampled at the global size's spacing)."""
    return float(min([size, *local.faces.values(), *local.edges.values()]))


#: an edge whose target size changes along it by more than this factor gets graded nodes
GRADED_RATIO = 1.5


def node_fractions(spacing: tuple[np.ndarray, np.ndarray], n: int) -> np.ndarray:
    """``(n + 1,)`` arc-length fractions of ``n`` segments placed by an edge's size (from
    :func:`edge_segments` with ``return_spacing``): equal shares of the integral of ``1 / h``."""
    s, g = spacing
    return np.interp(np.arange(n + 1) / n, g, s)


def wire_minimum(model: BRepModel, n: np.ndarray, least: int = 4) -> np.ndarray:
    """Counts with every closed edge cut in at least 3 and every wire holding at least ``least``
    boundary nodes (a seam counts twice), the longest edges of a short wire refined first.

    A tiny circle (a fillet run down to a point, a revolved profile closing near its axis) would
    otherwise get one segment from ``min_size`` and its wire two nodes: no polygon.
    """
    n = np.array(n, dtype=np.int64)
    for e in model.edges:
        if not e.degenerate and e.vertices[0] == e.vertices[1]:
            n[e.index] = max(n[e.index], 3)
    for f in model.faces:
        for w in f.wires:
            es = [ei for ei, _ in w if not model.edges[ei].degenerate]
            if not es:
                continue
            total = sum(int(n[ei]) for ei in es)
            uniq = sorted(set(es), key=lambda ei: -model.edges[ei].length / max(n[ei], 1))
            k = 0
            while total < least:
                e = uniq[k % len(uniq)]
                n[e] += 1
                total += es.count(e)  # a seam is listed twice: one more segment, two more nodes
                k += 1
    return n


def match_strip_sides(model: BRepModel, n: np.ndarray, *, width_factor: float = 2.0, size: float | None = None):
    """Matched node counts *and spacing* on the two long sides of thin strip faces (thread
    flanks, fillet bands), which a mapped grid one or two elements wide needs.

    A face is a strip when it has one wire and, once its short edges (shorter than three times
    its mean width ``w = area / (perimeter / 2)``) are taken out, its edges form exactly two
    chains, the long sides, and ``w`` is below ``width_factor`` mean segment lengths. Both sides
    get the larger of their two counts, split over each side's edges in proportion to their
    lengths, so that node i of one side faces node i of the other, never fewer on an edge than it
    had (one that would need more than twice its longer side is left alone), except that an
    edge under :data:`TINY_SHARE` of its side whose spacing alone would grow the count past
    :data:`TINY_RELIEF` times the longer side takes its proportional share (the M6 screw's root
    flat: a 1.2 mm edge refined 170 mm sides 1.8x, and the flank beside them met 2.4 times the
    nodes on one side as on the other). A sheet edge
    (:func:`sheet_edge` at ``size``) whose sides already agree keeps its counts, its sides
    evenly spaced like the matched ones (graded nodes on one side only would skew every quad of
    its one row). That can change face parities
    elsewhere: returns ``(counts, frozen edges)``, and the caller fixes parity again with the
    matched sides frozen (:func:`dmsh_cad.parity.fix_parity`). Repeated until no strip changes.
    """
    n = np.array(n, dtype=np.int64)
    frozen: set[int] = set()
    for _ in range(10):
        changed = False
        for f in model.faces:
            strip = strip_of(model, f)
            if strip is None:
                continue
            wire, lengths, perim, width, chains = strip
            seg = perim / max(int(sum(n[e] for e in wire)), 1)
            if width > width_factor * seg:
                continue
            sides = [int(sum(n[wire[k]] for k in c)) for c in chains]
            if sides[0] == sides[1]:
                if size is not None and sheet_edge(model, f, size):
                    frozen.update(int(e) for e in wire)  # a sheet edge matched already: even too
                continue
            # enough nodes that no edge of either side gets fewer segments than it has (at most
            # twice the longer side; beyond that the strip is left to the mesher)
            floors = [np.array([n[wire[k]] for k in c], dtype=np.int64) for c in chains]
            S = _matched_total(sides, lengths, chains, floors)
            if S > TINY_RELIEF * max(sides):
                # a tiny edge of a side (a thread flat's end) would refine the whole strip to
                # its own spacing: it takes its share of the sides' count instead
                relieved = [np.where(lengths[c] < TINY_SHARE * lengths[c].sum(), 1, fl) for c, fl in zip(chains, floors)]
                S_relieved = _matched_total(sides, lengths, chains, relieved)
                if S_relieved <= TINY_RELIEF * max(sides):
                    S, floors = S_relieved, relieved
            if S > STRIP_GROWTH * max(sides):
                continue
            wants = [_split_count(S, lengths[c], floor=fl) for c, fl in zip(chains, floors)]
            S = max(sum(w) for w in wants)
            wants = [_split_count(S, lengths[c], floor=fl) for c, fl in zip(chains, floors)]
            if sum(wants[0]) != sum(wants[1]):
                continue
            for c, want in zip(chains, wants):
                for k, m in zip(c, want):
                    if n[wire[k]] != m:
                        n[wire[k]] = m
                        changed = True
            frozen.update(int(e) for e in wire)  # the ends too: a mapped grid needs them equal
        if not changed:
            break
    return n, frozen


#: a strip's sides are matched only where that takes at most this many times its longer side's
#: count (more, and the strip is left to the interval assignment and the mesher)
STRIP_GROWTH = 2.0
#: an edge shorter than this share of its side of a strip ...
TINY_SHARE = 0.02
#: ... whose spacing would grow the matched count past this many times the longer side's takes
#: its proportional share of the count instead (:func:`match_strip_sides`)
TINY_RELIEF = 1.25


def _matched_total(sides: list[int], lengths: np.ndarray, chains, floors) -> int:
    """The least count both sides of a strip can share with each edge keeping at least its
    floor when the count is split in proportion to the lengths."""
    S = max(sides)
    for c, fl in zip(chains, floors):
        Lc = lengths[c].sum()
        for k, m in zip(c, fl):
            if m >= 2:
                S = max(S, int(np.ceil(m * Lc / lengths[k] - 1e-9)))
    return S


def _split_count(total: int, lengths: np.ndarray, floor=None) -> list[int]:
    """``total`` split over edges in proportion to their lengths, each at least 1 and at least
    ``floor`` (largest remainders get the rounding; the sum exceeds ``total`` only where the
    floors demand it)."""
    x = total * lengths / lengths.sum()
    lo = np.ones(len(x), dtype=np.int64) if floor is None else np.maximum(np.asarray(floor, dtype=np.int64), 1)
    m = np.maximum(np.floor(x).astype(np.int64), lo)
    while m.sum() < total:
        m[int(np.argmax(x - m))] += 1
    while m.sum() > total and (m > lo).any():
        k = int(np.argmax(np.where(m > lo, m - x, -np.inf)))
        m[k] -= 1
    return [int(v) for v in m]
