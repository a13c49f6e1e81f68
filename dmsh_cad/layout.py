"""The decompose and intervals stages: cuts decided on the geometry, then every count at once.

1. **decompose** — each whole-face block, in its frame and on a fine sampling of its edges (the
   size field's own counts), is cut into blocks (hole cuts, reflex splits:
   :mod:`dmsh_cad.decompose`; simply connected but where a hole had no valid cut), and each block's corners are classified for submapping
   (:func:`dmsh_cad.submap.corner_types`). Cut ends and corners become *breaks*: points of
   the CAD edges where a node must sit whatever the final counts.
2. **intervals** — the breaks cut every CAD edge into *pieces*; pieces and cuts are the curves of
   one integer program (:mod:`dmsh_cad.intervals`): every block's total even, every submappable
   block's opposite directions equal (E = W, N = S), counts near the size field's. A CAD edge's
   count is the sum of its pieces', the same for every face that has it, so conformity holds.
3. The edges are then sampled at those counts with a node on every break
   (:meth:`Layout.fractions`), the frames are made again on that sampling, and
   :func:`apply_layout` cuts those blocks along the same cuts, each cut sampled once (its
   nodes are virtual nodes shared by the blocks on both sides).

Faces that are not one whole block in scaled UV or a band frame (poles, fans, cubed spheres,
flattened faces) are not cut: their CAD edges still take part, with the face's parity.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal, get_args

import numpy as np

import occ_bridge as ob
from agents.geometry.loops import signed_area

from .blocks import Block
from .decompose import apply_cuts, decompose
from .errors import MeshingError
from .faces import FacePlan
from .intervals import IntervalProblem, assign_intervals
from .parity import counted_edges
from .sampling import EdgeSampling
from .sizing import node_fractions, sheet_edge, strip_of
from .submap import eligible_types
from .unionfind import UnionFind

__all__ = ["Layout", "plan_layout", "apply_layout", "cut_block", "sides_match", "Decompose", "DECOMPOSE_NAMES", "hole_chooser_for"]

#: "auto": the best decomposition available (the geometric one until the agents ship);
#: "geometric": hole cuts and reflex splits by the geometric choosers; "agent": the hole cuts
#: by the hole agent (agents/weights/hole.pt, the geometric chooser for a hole where no action
#: of the agent is valid), the reflex splits geometric; "none": no cuts (the counts are still
#: chosen by the integer program, with submapping)
Decompose = Literal["auto", "geometric", "agent", "none"]
DECOMPOSE_NAMES: tuple[str, ...] = get_args(Decompose)
#: frames whose blocks may be cut (their inverse is exact and cheap)
CUT_FRAMES = ("uv", "band")
#: a piece keeps at least this share of its size-driven count (never fewer than one segment):
#: the program may refine an edge to balance a block, never coarsen it (a coarser boundary
#: costs the unstructured meshers their minimum: ftc10 0.383 -> 0.244 at 0.6)
PIECE_LOWER = 1.0
#: whether a face some of whose cut blocks do not balance keeps the cuts of the balanced ones
#: (see :func:`plan_layout`); otherwise it is not cut. Off by default: measured on 2026-12-16
#: (both sides with the first patch repair, which ran the whole cascade per patch) it takes box_sides' irregular share 0.204 -> 0.145 and its mean
#: 0.914 -> 0.922, featuretype's 0.140 -> 0.134, but ctc03's mean 0.923 -> 0.918, and costs
#: 1.5-2x the time on ctc03 and featuretype: "auto" meshes each such face whole as well
#: wherever its cut mesh's 3D minimum is under 0.6, and often keeps the whole one
PARTIAL_CUTS = False
#: a face whose cut blocks all balance but those that kept holes (no hole cut was valid for
#: them: the unstructured methods mesh them whole or cut alike) keeps its cuts
HOLED_REMAINDER = True
#: ... where the balanced blocks cover at least this share of the face's area
PARTIAL_MIN_SHARE = 0.5
#: a typed sub-block too tapered for a grid (its opposite sides' ideal counts do not match:
#: no balance groups in the program) counts as balanced when the layout decides whether a face
#: keeps its cuts; it is then meshed by the unstructured methods, on a smaller region than the
#: whole face. Measured 2026-12-22 with it off (such faces meshed whole): box_sides' irregular
#: share 0.095 -> 0.128 and minimum 0.321 -> 0.280 (its two large slotted faces go to the
#: fallback's 1-to-3 rings whole), featuretype 0.071 -> 0.084; nist_ctc01 3.9 -> 0.4 s in
#: the lift (its two cut faces are no longer meshed whole again to compare), mean 0.936 -> 0.941
TAPERED_CUTS = True
#: a cut has at least this many segments, so that no block of two or three curves is left with
#: fewer than four nodes
CUT_LOWER = 2
#: and at most this many times it
PIECE_UPPER = 2.5


@dataclass(frozen=True, eq=False)
class SubBlock:
    """One block of a face, decided on the fine sampling.

    Attributes:
        block: the face's fine block; ``loops`` index its points (outer CCW, holes CW).
        types: fine key -> submap type of that node (non-zero only; empty: not submapped).
        made: "whole face", "hole cut" or "split".
        cut_of: ``(a, b)`` point pair -> ``(cut id, forward)`` for the cuts of its face.
    """

    block: Block
    loops: tuple
    types: dict
    made: str
    cut_of: dict


#: a traversal of a curve by a sub-block loop: ``(curve, start key, end key, cut id or -1,
#: forward)``; a piece is walked along the face's boundary, a cut from end to end
Traversal = tuple


@dataclass
class Layout:
    """The result of the decompose and intervals stages.

    Attributes:
        breaks: edge -> sorted fine node indices that are piece ends (0 and n0 included).
        piece_counts: edge -> final count of each of its pieces.
        cuts: per cut ``(face, key_a, key_b, count)``, keys on the fine sampling.
        faces: face -> its SubBlocks, and ``walks`` face -> per SubBlock its loops as
            traversals; ``balanced`` face -> per SubBlock whether its submap balance holds.
        seconds: time of the integer program.
        even: edges whose nodes are spread evenly (the long sides of thin strips).
        partial: faces cut only along the cuts that bound a balanced block (see
            :func:`plan_layout`): their unbalanced blocks are the remainder, meshed
            unstructured.
    """

    breaks: dict
    piece_counts: dict
    cuts: list = field(default_factory=list)
    faces: dict = field(default_factory=dict)
    walks: dict = field(default_factory=dict)
    balanced: dict = field(default_factory=dict)
    seconds: float = 0.0
    even: set = field(default_factory=set)
    partial: set = field(default_factory=set)

    @property
    def counts(self) -> np.ndarray:
        """``(E,)`` final segment count of every CAD edge: the sum of its pieces'."""
        return np.array([int(self.piece_counts[e].sum()) for e in sorted(self.piece_counts)], dtype=np.int64)

    def fractions(self, edge: int, fine_fractions: np.ndarray) -> np.ndarray:
        """``(n + 1,)`` arc-length fractions of the edge's final nodes: each piece's nodes
        spread as the fine sampling's were, a node exactly on every break (evenly on the
        edges of :attr:`even`)."""
        br, pc = self.breaks[edge], self.piece_counts[edge]
        if edge in self.even:
            return np.linspace(0.0, 1.0, int(pc.sum()) + 1)
        j = np.concatenate([np.linspace(br[k], br[k + 1], pc[k] + 1)[:-1] for k in range(len(pc))] + [br[-1:]])
        return np.interp(j, np.arange(len(fine_fractions)), fine_fractions)

    def keeps_cuts(self, face: int) -> bool:
        """Whether the face is meshed as its blocks: where every block of it that a cut made
        is balanced for a submap (with :data:`HOLED_REMAINDER`, every one but those that kept
        holes, when at least one is), or (a :attr:`partial` face) some are and the rest is the
        remainder the unstructured methods take. Otherwise the blocks left to the unstructured
        methods would add corners (irregular nodes) and fronts without a structured gain, so
        such a face is meshed whole on the same nodes (its total is even: each block's is,
        and every cut node is counted twice)."""
        if not self.is_cut(face):
            return True
        subs = self.faces[face]
        if all(ok or (HOLED_REMAINDER and len(sb.loops) > 1) for ok, sb in zip(self.balanced[face], subs)):
            return any(self.balanced[face])
        return face in self.partial and any(self.balanced[face])

    def is_cut(self, face: int, block: int | None = None) -> bool:
        """Whether a cut bounds the face (or its sub-block ``block``)."""
        walks = self.walks[face] if block is None else [self.walks[face][block]]
        return any(tr[3] >= 0 for w in walks for lp in w for tr in lp)

    def final_key(self, key) -> tuple:
        """The final key of a fine break key ``(edge, j)``."""
        e, j = key
        k = int(np.searchsorted(self.breaks[e], j))
        return (e, int(self.piece_counts[e][:k].sum()))


def fine_fractions(model: ob.BRepModel, spacing, counts) -> dict[int, np.ndarray]:
    """The fine sampling's arc-length fractions per edge (graded where ``spacing`` has it)."""
    out = {}
    for e in model.edges:
        n = int(counts[e.index])
        sp = spacing.get(e.index)
        out[e.index] = node_fractions(sp, n) if sp is not None else np.arange(n + 1) / n
    return out


def layout_block(model: ob.BRepModel, plan: FacePlan) -> tuple[Block | None, bool]:
    """``(block, cuttable)``: the face's one block when the layout may submap it (a whole face
    in a cut frame, no pole or virtual node on it), and whether it may also be cut (no seam
    on it either: a seam's nodes appear twice in its loop)."""
    if len(plan.blocks) != 1 or plan.patches or plan.fans:
        return None, False
    b = plan.blocks[0]
    if b.frame not in CUT_FRAMES or b.made != "whole face":
        return None, False
    for ei, _ in b.keys:
        if ei == "v" or model.edges[ei].degenerate:
            return None, False
    return b, not any(model.edges[ei].seam for ei, _ in b.keys)


def hole_chooser_for(decompose: str):
    """The hole chooser of a ``decompose`` option: the hole agent's for ``"agent"``
    (:func:`agents.hole.chooser.load_chooser`: the weights of ``$DMSH_HOLE_WEIGHTS``, else
    ``agents/weights/hole.pt``), None (the geometric chooser) for the others.

    Raises:
        DependencyMissing: ``"agent"`` and no weights file (its message names the file and the
            training command).
    """
    if decompose != "agent":
        return None
    from agents.hole.chooser import load_chooser

    return load_chooser()


def cut_block(points: np.ndarray, loops, h: float, corner: np.ndarray | None = None, hole_chooser=None):
    """Hole cuts, then reflex splits of the blocks a submap cannot take (a submapped grid
    handles reflex corners itself, and a split only adds irregular nodes there).

    Args:
        points: ``(n, 2)`` boundary nodes; ``loops``: outer CCW, holes CW.
        h: the element length the cut rules are measured in.
        corner: ``(n,)`` bool, the nodes reflex splits may start at (CAD vertices).
        hole_chooser: who chooses the hole cuts (:data:`dmsh_cad.decompose.HoleChooser`;
            None: the geometric chooser); the reflex splits are the geometric chooser's.

    Returns:
        ``(cuts, blocks, kinds)`` as :class:`dmsh_cad.decompose.Decomposition` has them.
    """
    d = decompose(points, list(loops), h, reflex=False, hole_chooser=hole_chooser)
    cuts, blocks, kinds = list(d.cuts), [], []
    for lps, kind in zip(d.blocks, d.kinds):
        # a block that kept holes (none had a valid cut) is no submap either: split it too
        if len(lps) > 1 or eligible_types(points, lps[0]) is None:
            used = {n for c in cuts for n in c}
            d2 = decompose(points, list(lps), h, holes=False, corner=corner)
            if d2.cuts and not any(a in used or b in used for a, b in d2.cuts):
                cuts.extend(d2.cuts)
                blocks.extend(d2.blocks)
                kinds.extend(["split"] * len(d2.blocks))
                continue
        blocks.append(lps)
        kinds.append(kind)
    return tuple(cuts), tuple(blocks), tuple(kinds)


def kept_cuts(points, loops, cuts, blocks, kinds, keep: frozenset):
    """A decomposition cut along only the cuts in ``keep`` (``(a, b)`` pairs, either way
    round), less any cut that no longer separates two blocks (a hole's cut whose partner was
    dropped: a bridge of the graph whose nodes are the loops and whose edges are the cuts).
    A block made the same as before keeps its kind; a merged one is a ``"hole cut"`` block
    where the region has holes, a ``"split"`` one otherwise.

    Returns:
        ``(cuts, blocks, kinds)`` as :func:`cut_block` has them.
    """
    kept = [c for c in cuts if c in keep or c[::-1] in keep]
    loop_of = {int(i): k for k, lp in enumerate(loops) for i in lp}
    ends = [(loop_of[int(a)], loop_of[int(b)]) for a, b in kept]
    kept = [c for i, c in enumerate(kept) if not _is_bridge(ends, i, len(loops))]
    if not kept:
        return (), (tuple(loops),), ("whole",)
    before = {frozenset(np.asarray(b[0]).tolist()): k for b, k in zip(blocks, kinds)}
    merged = "hole cut" if len(loops) > 1 else "split"
    new = apply_cuts(points, loops, kept)
    return tuple(kept), tuple(new), tuple(before.get(frozenset(b[0].tolist()), merged) for b in new)


def _is_bridge(ends: list[tuple[int, int]], i: int, n: int) -> bool:
    """Whether edge ``i`` of a multigraph on ``n`` nodes (``ends`` per edge) lies on no cycle."""
    a, b = ends[i]
    if a == b:
        return False
    sets = UnionFind(n)
    for k, (p, q) in enumerate(ends):
        if k != i:
            sets.union(p, q)
    return sets.find(a) != sets.find(b)


def spacing_at(block: Block) -> np.ndarray:
    """``(n,)`` the boundary spacing at each point of a block: the mean length of its two
    segments (in the block's frame)."""
    h = np.zeros(len(block.points))
    for lp in block.loops:
        seg = np.linalg.norm(block.points[np.roll(lp, -1)] - block.points[lp], axis=1)
        h[lp] = 0.5 * (seg + np.roll(seg, 1))
    return h


def decompose_block(
    block: Block, size: float, decomposition: str, cuts: list, counts: np.ndarray, keep: frozenset | None = None, hole_chooser=None
) -> list[SubBlock]:
    """The block's sub-blocks on the fine sampling (its cuts appended to ``cuts`` as
    ``(face, key_a, key_b, ideal count)``); ``keep``: only those cuts (point pairs) of the
    decomposition are made (see :func:`kept_cuts`); ``hole_chooser`` as in :func:`cut_block`."""
    h = spacing_at(block)
    if decomposition == "none":
        d_cuts, d_blocks, kinds = (), (block.loops,), ("whole",)
    else:
        # the element length the cut rules are measured in: between the global size and the
        # block's own boundary spacing (the size field refines it well below the global size
        # near small features; the spacing alone cut more but balanced fewer blocks)
        corner = np.array([j == 0 or j == counts[e] for e, j in block.keys])  # CAD vertices
        rule_h = 0.5 * (size + float(np.median(h)))
        d_cuts, d_blocks, kinds = cut_block(block.points, block.loops, rule_h, corner, hole_chooser)
        if keep is not None:
            d_cuts, d_blocks, kinds = kept_cuts(block.points, block.loops, d_cuts, d_blocks, kinds, keep)
    h_cut = min(size, float(np.median(h)))  # a cut's nodes: the block's spacing, evenly
    keys = block.keys
    cut_of = {}
    for a, b in d_cuts:
        a, b = int(a), int(b)
        length = float(np.linalg.norm(block.points[a] - block.points[b]))
        cut_of[(a, b)] = (len(cuts), True)
        cut_of[(b, a)] = (len(cuts), False)
        cuts.append((block.face, keys[a], keys[b], length / h_cut))
    subs = []
    for loops, kind in zip(d_blocks, kinds):
        types = {}
        if len(loops) == 1:
            loop = np.asarray(loops[0])
            t = eligible_types(block.points, loop)
            if t is not None:
                types = {keys[int(loop[k])]: int(t[k]) for k in np.flatnonzero(t)}
                if len(types) != np.count_nonzero(t):  # a corner on a node met twice (a seam)
                    types = {}
        made = "whole face" if not d_cuts else {"whole": "whole face"}.get(kind, kind)
        subs.append(SubBlock(block, tuple(np.asarray(lp) for lp in loops), types, made, cut_of))
    return subs


def walk(sb: SubBlock, loop: np.ndarray, breaks: dict, piece) -> list[Traversal]:
    """A sub-block loop as traversals of whole curves (pieces between breaks, cuts)."""
    keys = sb.block.keys
    n = len(loop)
    is_break = [keys[int(i)][1] in breaks[keys[int(i)][0]] for i in loop]
    start = next(k for k in range(n) if is_break[k] or (int(loop[k]), int(loop[(k + 1) % n])) in sb.cut_of)
    out, cur = [], None
    for s in range(n):
        k = (start + s) % n
        a, b = int(loop[k]), int(loop[(k + 1) % n])
        if (a, b) in sb.cut_of:
            c, fwd = sb.cut_of[(a, b)]
            out.append((-1, keys[a], keys[b], c, fwd))
            continue
        if cur is None:
            cur = [piece(keys[a], keys[b]), keys[a]]
        if is_break[(k + 1) % n]:
            out.append((cur[0], cur[1], keys[b], -1, True))
            cur = None
    return out


def plan_layout(
    model: ob.BRepModel,
    plans: list[FacePlan],
    fine: EdgeSampling,
    size: float,
    *,
    decomposition: Decompose = "auto",
    at_least: bool = False,
    strips: tuple[set, np.ndarray] | None = None,
    hole_chooser=None,
) -> Layout:
    """Cuts and corners on the fine sampling, then every count at once (see the module).

    A face some of whose cut blocks do not balance is not cut; with :data:`PARTIAL_CUTS` it
    keeps the cuts that bound a balanced block instead: the unbalanced blocks on both sides of every other cut merge into one remainder
    that the unstructured methods mesh (:func:`remainder_cuts`). A face none of whose cut
    blocks balances, or that still does not balance so cut, is not cut. The cuts dropped would
    still leave breaks on the face's edges, so the program runs again after each change; a
    face only ever goes from all its cuts to some to none, so that ends.

    ``at_least``: the fine counts are the least each piece may have (counts a user gave).
    ``strips``: ``(edges, counts)`` of :func:`dmsh_cad.sizing.match_strip_sides`: those edges
    (the long sides of thin strips) get at least those counts, evenly spaced.
    ``hole_chooser``: who chooses the hole cuts (:func:`hole_chooser_for`; None: the geometric
    chooser)."""
    strips = strips or (set(), fine.counts)
    keep: dict[int, frozenset] = {}
    layout = _solve(model, plans, fine, size, decomposition, at_least, keep, strips, hole_chooser)
    seconds = layout.seconds
    while drop := {
        f: remainder_cuts(layout, f) if PARTIAL_CUTS and f not in keep else frozenset()
        for f in layout.faces
        if not layout.keeps_cuts(f)
    }:
        keep.update(drop)
        layout = _solve(model, plans, fine, size, decomposition, at_least, keep, strips, hole_chooser)
        seconds += layout.seconds
    layout.seconds = seconds
    return layout


def remainder_cuts(layout: Layout, face: int) -> frozenset:
    """The cuts of a face (as ``(a, b)`` fine point pairs) that bound a balanced block; empty
    where the balanced blocks cover less than :data:`PARTIAL_MIN_SHARE` of the face's area
    (the remainder would be most of the face, meshed by the same methods as the whole face, and
    "auto" then meshes it whole as well to compare)."""
    subs = layout.faces[face]
    area = np.array([_block_area(sb.block.points, sb.loops) for sb in subs])
    if area[np.array(layout.balanced[face], dtype=bool)].sum() < PARTIAL_MIN_SHARE * area.sum():
        return frozenset()
    sides: dict[int, list[bool]] = {}
    for w, ok in zip(layout.walks[face], layout.balanced[face]):
        for c in {tr[3] for lp in w for tr in lp if tr[3] >= 0}:
            sides.setdefault(c, []).append(ok)
    pair = {c: ab for sb in subs for ab, (c, fwd) in sb.cut_of.items() if fwd}
    return frozenset(pair[c] for c, ok in sides.items() if any(ok))


def _block_area(points: np.ndarray, loops) -> float:
    """The area of a block (its holes' signed areas are negative)."""
    return float(sum(signed_area(points[np.asarray(lp)]) for lp in loops))


def _solve(model, plans, fine: EdgeSampling, size: float, decomposition: str, at_least: bool, keep: dict, strips, hole_chooser=None) -> Layout:
    """One pass of :func:`plan_layout`: the faces in ``keep`` keep only those cuts."""
    E = len(model.edges)
    breaks: list[set[int]] = [{0, int(fine.counts[e])} for e in range(E)]
    cuts: list = []
    faces: dict[int, list[SubBlock]] = {}
    sheets, whole = sheet_sides(model, size), set()
    for _ in range(4):  # faces only ever go to whole: this ends
        cuts.clear()
        faces.clear()
        for f, plan in enumerate(plans):
            b, can_cut = layout_block(model, plan)
            if b is not None:
                how = decomposition if can_cut and keep.get(f, True) and f not in whole else "none"
                faces[f] = decompose_block(b, size, how, cuts, fine.counts, keep.get(f), hole_chooser)
        misaligned = _misaligned(sheets, faces, cuts, fine) - whole
        if not misaligned:
            break
        whole |= misaligned
    for subs in faces.values():
        for sb in subs:
            for e, j in sb.types:
                breaks[e].add(int(j))
    for _f, ka, kb, _ in cuts:
        breaks[ka[0]].add(int(ka[1]))
        breaks[kb[0]].add(int(kb[1]))
    br = {e: np.array(sorted(breaks[e]), dtype=np.int64) for e in range(E)}
    piece_of, ideal, lower, upper = _pieces(br, cuts, 1.0 if at_least else PIECE_LOWER)
    piece = _piece_finder(fine, br, piece_of)
    walks = {f: [[walk(sb, lp, br, piece) for lp in sb.loops] for sb in subs] for f, subs in faces.items()}
    # a strip's long sides: at least the finer one's count, evenly spaced
    least = {e: int(strips[1][e]) for e in strips[0] if len(br[e]) == 2}
    for a, b in strip_sides(faces, walks, br):
        least[a] = least[b] = max(least.get(a, 0), least.get(b, 0), int(br[a][-1]), int(br[b][-1]))
    for e, k in least.items():
        lower[piece_of[e][0]] = max(lower[piece_of[e][0]], k)
        upper[piece_of[e][0]] = max(upper[piece_of[e][0]], k)
    problem = _problem(model, plans, faces, walks, piece_of, ideal, lower, upper)
    sol = assign_intervals(problem)
    pieces = {e: sol.counts[s:t].astype(np.int64) for e, (s, t) in piece_of.items()}
    C0 = len(ideal) - len(cuts)
    cut_list = [(f, ka, kb, int(sol.counts[C0 + i])) for i, (f, ka, kb, _) in enumerate(cuts)]
    # a typed block left out of the balance (too tapered for a grid: no groups) counts as
    # balanced unless TAPERED_CUTS is off (the solution calls every block without groups so)
    grouped = set(problem.balance_block.tolist())
    balanced, k = {}, 0
    for f, subs in faces.items():
        balanced[f] = [bool(sol.balanced[k + i]) and bool(sb.types) and (TAPERED_CUTS or k + i in grouped) for i, sb in enumerate(subs)]
        k += len(subs)
    partial = {f for f, k in keep.items() if k}
    return Layout(br, pieces, cut_list, faces, walks, balanced, sol.seconds, set(least), partial)


#: a four-sided face is a thin strip when its long sides have at least this many times the
#: segments of its short ones
STRIP_RATIO = 4


def strip_sides(faces: dict, walks: dict, br: dict) -> list[tuple[int, int]]:
    """The long sides ``(edge, edge)`` of thin four-sided faces (a plate's side, a fillet
    band): each side one whole edge with no break inside, the short sides at most
    1 / :data:`STRIP_RATIO` as many fine segments. Two different gradings along the two sides
    would skew the grid between them, so the pipeline spreads their nodes evenly at the finer
    side's count (as :func:`dmsh_cad.sizing.match_strip_sides` does without this stage)."""
    out = []
    for f, subs in faces.items():
        if len(subs) != 1 or len(subs[0].types) != 4 or len(subs[0].loops) != 1:
            continue
        sb, loop = subs[0], walks[f][0][0]
        at = [k for k, tr in enumerate(loop) if sb.types.get(tr[1], 0) == 1]
        if len(at) != 4 or len(loop) != 4 or any(tr[3] >= 0 for tr in loop):
            continue
        edges = [tr[1][0] for tr in loop]
        if any(len(br[e]) != 2 for e in edges) or len(set(edges)) != 4:
            continue
        n = [int(br[e][-1]) for e in edges]
        for a in (0, 1):
            if min(n[a], n[a + 2]) >= STRIP_RATIO * max(n[a + 1], n[(a + 3) % 4]):
                out.append((edges[a], edges[a + 2]))
    return out


def sheet_sides(model: ob.BRepModel, size: float) -> list[tuple[int, int, float]]:
    """``(side a, side b, width)`` of every sheet edge (:func:`dmsh_cad.sizing.sheet_edge`):
    its two long sides, which the sizing did not refine by the strip's width, so that a
    one-row mapped grid crosses it; that needs their nodes to face each other."""
    out = []
    for f in model.faces:
        if sheet_edge(model, f, size):
            wire, _, _, width, chains = strip_of(model, f, seams=True)
            out.append((int(wire[chains[0][0]]), int(wire[chains[1][0]]), float(width)))
    return out


def _misaligned(sheets, faces: dict, cuts: list, fine: EdgeSampling) -> set[int]:
    """The faces whose cuts or corners break a sheet edge's long side where the other side is
    not broken too (within three widths): cut, they would skew every quad across the strip
    (both faces of a plate cut alike break both sides alike, and may keep their cuts)."""
    by_edge: dict[int, list[tuple[int, int]]] = {}  # edge -> (fine node, face) of its breaks
    for f, subs in faces.items():
        for sb in subs:
            for e, j in sb.types:
                if e != "v":
                    by_edge.setdefault(e, []).append((int(j), f))
    for f, ka, kb, _ in cuts:
        for e, j in (ka, kb):
            if e != "v":
                by_edge.setdefault(e, []).append((int(j), f))
    bad: set[int] = set()
    for a, b, width in sheets:
        for this, other in ((a, b), (b, a)):
            here = [(j, f) for j, f in by_edge.get(this, []) if 0 < j < fine.counts[this]]
            there = [fine.xyz[fine.node_id((other, j))] for j, _ in by_edge.get(other, []) if 0 < j < fine.counts[other]]
            for j, f in here:
                p = fine.xyz[fine.node_id((this, j))]
                if not there or min(float(np.linalg.norm(p - q)) for q in there) > 3.0 * width:
                    bad.add(f)
    return bad


def _pieces(br: dict, cuts: list, least: float):
    """Curves: every edge's pieces (between consecutive breaks), then the cuts; their ideal
    counts and bounds."""
    ideal, lower, upper, piece_of = [], [], [], {}
    for e in sorted(br):
        b = br[e]
        s = len(ideal)
        for k in range(len(b) - 1):
            w = float(b[k + 1] - b[k])
            ideal.append(w)
            lower.append(max(1, int(np.ceil(least * w))))
            upper.append(max(int(np.ceil(PIECE_UPPER * w)), 4))
        piece_of[e] = (s, len(ideal))
    for _f, _ka, _kb, w in cuts:
        ideal.append(max(float(w), 1.0))
        lower.append(CUT_LOWER)
        upper.append(max(int(np.ceil(PIECE_UPPER * w)), 4))
    return piece_of, np.array(ideal), np.array(lower, dtype=np.int64), np.array(upper, dtype=np.int64)


def _piece_finder(fine: EdgeSampling, br: dict, piece_of: dict):
    """``piece(key_a, key_b)``: the curve of the fine segment between two consecutive keys."""

    def piece(key_a, key_b) -> int:
        (ea, ja), (eb, jb) = key_a, key_b
        if ea == eb and abs(ja - jb) == 1:
            e, j = ea, min(ja, jb)
        elif ja + 1 == fine.counts[ea] and fine.node_id((ea, ja + 1)) == fine.node_id(key_b):
            e, j = ea, ja
        elif ja == 1 and fine.node_id((ea, 0)) == fine.node_id(key_b):
            e, j = ea, 0
        elif jb + 1 == fine.counts[eb] and fine.node_id((eb, jb + 1)) == fine.node_id(key_a):
            e, j = eb, jb
        elif jb == 1 and fine.node_id((eb, 0)) == fine.node_id(key_a):
            e, j = eb, 0
        else:  # an edge of one segment between two vertices: the edge whose ends they are
            e, j = (ea if fine.counts[ea] == 1 else eb), 0
        k = int(np.searchsorted(br[e], j, side="right")) - 1
        return piece_of[e][0] + k

    return piece


def _problem(model, plans, faces, walks, piece_of, ideal, lower, upper) -> IntervalProblem:
    """Parity for every block (a sub-block, or a face not cut: its counted edges), submap
    balance (E = W, N = S) for every submappable sub-block."""
    blocks, balance, balance_block = [], [], []
    n_pieces = max((t for _, t in piece_of.values()), default=0)
    for f, subs in faces.items():
        for sb, loops in zip(subs, walks[f]):
            blk = len(blocks)
            curves = [tr[0] if tr[3] < 0 else n_pieces + tr[3] for lp in loops for tr in lp]
            blocks.append(np.array(curves, dtype=np.int64))
            if not sb.types:
                continue
            cum, dirs = 0, []
            for tr, c in zip(loops[0], curves):
                cum += sb.types.get(tr[1], 0)
                dirs.append((c, cum % 4))
            groups = [(np.array([c for c, d in dirs if d == p], dtype=np.int64),
                       np.array([c for c, d in dirs if d == m], dtype=np.int64)) for p, m in ((0, 2), (1, 3))]
            if not all(sides_match(ideal[a], ideal[b]) for a, b in groups):
                continue  # a strongly tapered block is not meant for a grid
            for g in groups:
                balance.append(g)
                balance_block.append(blk)
    for f, plan in enumerate(plans):
        if f not in faces and (plan.blocks or plan.fans):
            blocks.append(np.array([c for e in counted_edges(model, f) for c in range(*piece_of[e])], dtype=np.int64))
    return IntervalProblem(
        ideal=ideal, lower=lower, upper=upper, fixed=None, blocks=tuple(blocks),
        parity=np.ones(len(blocks), dtype=bool), balance=tuple(balance),
        balance_block=np.array(balance_block, dtype=np.int64),
    )


def apply_layout(
    model: ob.BRepModel, plans: list[FacePlan], sampling: EdgeSampling, layout: Layout, base: int
) -> tuple[list[FacePlan], list[np.ndarray]]:
    """The final plans: each face the layout decided on, cut along its cuts on the final
    sampling, its sub-blocks given their submap types. Every cut is sampled once, evenly in
    the face's frame, its nodes virtual nodes from ``base`` on, shared by both its sides.

    Returns:
        The plans and the xyz of the new virtual nodes.
    """
    out, virtual = [], []
    cut_nodes: dict[int, tuple[list, np.ndarray]] = {}  # cut -> (keys of its interior nodes, uv)
    for f, plan in enumerate(plans):
        if f not in layout.faces or len(plan.blocks) != 1 or not layout.keeps_cuts(f):
            out.append(plan)
            continue
        block = plan.blocks[0]
        index = {}
        for i, k in enumerate(block.keys):
            index.setdefault(k, i)
        subs = []
        for sb, loops, ok in zip(layout.faces[f], layout.walks[f], layout.balanced[f]):
            subs.append(_final_block(model, sampling, block, sb, loops, ok, layout, index, cut_nodes, base, virtual))
        out.append(FacePlan(subs, plan.patches, plan.fans, plan.virtual_xyz, block if layout.is_cut(f) else None))
    return out, virtual


def _final_block(model, sampling, block: Block, sb: SubBlock, loops, balanced: bool, layout: Layout, index, cut_nodes, base, virtual) -> Block:
    """One sub-block on the final sampling (see :func:`apply_layout`)."""
    if not any(tr[3] >= 0 for lp in loops for tr in lp):  # not cut: the face's own block
        types = None
        if balanced:
            types = np.zeros(len(block.points), dtype=np.int64)
            for key, t in sb.types.items():
                types[index[layout.final_key(key)]] = t
        return replace(block, corner_types=types)
    loops_uv, pts, types = [], [], []
    for lp in loops:
        x, uv, keys, t = _final_loop(model, block, sb, lp, layout, index, cut_nodes, base, virtual)
        loops_uv.append((uv, keys))
        pts.append(x)
        types.extend(t)
    points = np.concatenate(pts)
    sizes = np.cumsum([0] + [len(x) for x in pts])
    ids = np.array(sampling.node_ids(k for _, ks in loops_uv for k in ks), dtype=np.int64)
    return Block(block.face, block.frame, block.frame_a, block.frame_b, tuple(loops_uv), points,
                 tuple(np.arange(a, b) for a, b in zip(sizes[:-1], sizes[1:])), ids, sb.made,
                 np.array(types, dtype=np.int64) if balanced and len(loops) == 1 else None)


def _final_loop(model, block: Block, sb: SubBlock, loop, layout: Layout, index, cut_nodes, base, virtual):
    """One loop of a sub-block on the final sampling: ``(xy, uv, keys, types)``."""
    pts, uvs, keys, types = [], [], [], []
    uv_all = block.uv
    for _curve, ka, kb, c, fwd in loop:
        fa = index[layout.final_key(ka)]
        types.append(sb.types.get(ka, 0))
        if c >= 0:
            ks, uv, xy = _cut_nodes(model, block, layout, c, index, cut_nodes, base, virtual)
            if not fwd:
                ks, uv, xy = ks[::-1], uv[::-1], xy[::-1]
        else:
            run = _run(block, fa, index[layout.final_key(kb)])
            ks, uv, xy = [block.keys[i] for i in run], uv_all[run], block.points[run]
        pts.extend([block.points[fa][None], xy])
        uvs.extend([uv_all[fa][None], uv])
        keys.extend([block.keys[fa], *ks])
        types.extend([0] * len(ks))
    return np.concatenate(pts), np.concatenate(uvs), keys, types


def _run(block: Block, a: int, b: int) -> list[int]:
    """The point indices strictly between ``a`` and ``b`` along the block loop holding them."""
    for lp in block.loops:
        pos = np.flatnonzero(lp == a)
        if len(pos):
            n = len(lp)
            out, k = [], (int(pos[0]) + 1) % n
            while int(lp[k]) != b:
                out.append(int(lp[k]))
                k = (k + 1) % n
                if len(out) > n:
                    raise MeshingError(f"face {block.face}: a cut's end is not on the loop of its run")
            return out
    raise MeshingError(f"face {block.face}: a cut's end is not on its block")


def _cut_nodes(model, block: Block, layout: Layout, c: int, index, cut_nodes, base, virtual):
    """The interior nodes of cut ``c`` from its first end to its second: ``(keys, uv, xy)``,
    made once (evenly spaced in the face's frame) and then shared."""
    if c not in cut_nodes:
        _f, ka, kb, m = layout.cuts[c]
        pa, pb = block.points[index[layout.final_key(ka)]], block.points[index[layout.final_key(kb)]]
        t = np.arange(1, m)[:, None] / m
        xy = pa + t * (pb - pa)
        if block.frame == "uv":
            uv = np.linalg.solve(block.frame_a, xy.T).T
        else:
            uv = block.frame_a.to_uv(xy)
        keys = [("v", base + len(virtual) + i) for i in range(len(xy))]
        if len(xy):
            virtual.extend(ob.uv_to_xyz(model, block.face, uv))
        cut_nodes[c] = (keys, uv.reshape(-1, 2), xy.reshape(-1, 2))
    return cut_nodes[c]


#: opposite sides whose size-driven counts differ by more than this factor are not forced
#: equal (a fillet band closing on a tiny circle): the block is left to the unstructured methods
BALANCE_RATIO = 2.0


def sides_match(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two opposite sides (ideal counts of their curves) may be made equal."""
    sa, sb = float(a.sum()), float(b.sum())
    return min(sa, sb) > 0 and max(sa, sb) <= BALANCE_RATIO * min(sa, sb)
