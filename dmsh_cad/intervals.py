"""Interval assignment: the segment count of every curve, by integer programming.

As in Cubit's interval assignment for submapping, the model is a set of *curves* (pieces of CAD
edges and cuts inside faces) and *blocks* (regions to mesh, each bounded by curves). Every curve
``c`` gets an integer segment count ``n_c`` with

* ``lower_c <= n_c <= upper_c``, and ``n_c = fixed_c`` where a count is given;
* **hard parity**: the total ``sum(n over its curves)`` of a parity block is even (a curve
  listed twice, a seam, counts twice);
* **soft balance**: a balance group wants ``sum(n[plus]) == sum(n[minus])`` (a submapped or
  mapped block has two, E == W and N == S); each unit of imbalance costs ``BIG``
  (:data:`BALANCE_PENALTY` x largest weight x number of curves), so balance wins over closeness
  whenever it can be had, and a model whose blocks cannot all be balanced still solves;
* objective ``sum_c w_c |n_c - ideal_c| + BIG sum_g |imbalance_g|``.

Parity is a sum-even (XOR) constraint, and HiGHS's branch and bound is poor at those: written as
``sum(n over block) = 2 k_b`` with an integer ``k_b`` per block, it found no feasible point within
5 s on 500 curves of 200 blocks sharing them, and took 2 s over 86 free curves. So the solve is
split, as in Mitchell's *High Fidelity Interval Assignment* (IMR 1997), into a program without
parity, a parity step and a nearby program with parity built in:

1. **relaxed**: the integer program above without parity (:func:`scipy.optimize.milp`); curves in
   no balance group are on their own and are simply rounded.
2. **parity pattern**: one-segment changes that make every parity block even. A change flips
   the parity of the one or two parity blocks its curve bounds, so the odd blocks are joined in
   pairs (or to a curve of one parity block only) by paths of changes, found on a graph whose
   edges cost what the changes add, imbalance included: a path crossing a mapped block by two
   opposite sides, with one sign, keeps it balanced (:func:`_parity_paths`). Curves in three or
   more parity blocks, and blocks no path reaches, go to elimination over GF(2)
   (:func:`_gf2_flips`).
3. **nearby**: the integer program again over the changed curves and those sharing a balance
   group with them, each parity-bearing curve held to its parity (``n_c = r_c + 2 y_c``), which
   is sum-even free and so as easy as step 1; it settles the sizes and signs of the changes.

Step 2 is where this can miss the optimum (steps 1 and 3 are exact for what they are given). On
models whose curves each bound at most two blocks it came within 1 % of the exact optimum
(HiGHS on the ``k_b`` formulation, run to optimality on 150 curves); curves bounding three or
more blocks (non-manifold) are handled without regard to balance, so there it can leave blocks
unbalanced that could be balanced. Parity alone decides feasibility (a free curve whose range
holds two integers takes either parity); a set of blocks whose totals cannot all be even is
named in the error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse.csgraph import (
    breadth_first_order,
    connected_components,
    dijkstra,
    minimum_spanning_tree,
)

from .errors import MeshingError, OptionError

__all__ = [
    "BALANCE_PENALTY",
    "IntervalProblem",
    "IntervalSolution",
    "assign_intervals",
    "rounded_counts",
    "weighted_deviation",
]

#: Cost of one unit of imbalance, in units of (largest weight x number of curves). Fixing one
#: unit of imbalance moves at most every curve by a unit or two (a chain of shared sides), so
#: 1000 keeps balance first. HiGHS warns of "excessively large costs" on large models at this
#: value, yet solved them as fast, and as well, with 1e-5 to 1 times it.
BALANCE_PENALTY = 1000.0


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _index_array(value, name: str, n: int) -> np.ndarray:
    """``value`` as a read-only 1D int64 array of indices into ``range(n)``."""
    arr = np.asarray(value)
    if arr.size == 0:
        return _frozen(np.zeros(0, dtype=np.int64))
    if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
        raise OptionError(f"{name} must be a 1D integer array, got {arr.dtype} {arr.shape}")
    if arr.min() < 0 or arr.max() >= n:
        raise OptionError(f"{name} refers to curves outside 0..{n - 1}")
    return _frozen(arr.astype(np.int64))


def _int_vector(value, name: str, n: int) -> np.ndarray:
    """``value`` as a ``(n,)`` int64 array; floats are accepted only when integral."""
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise OptionError(f"{name} must have shape ({n},), got {arr.shape}")
    if n and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or not np.all(arr == np.round(arr)):
            raise OptionError(f"{name} must hold integers")
    return arr.astype(np.int64)


@dataclass(frozen=True, eq=False)
class IntervalProblem:
    """The segment-count problem of a mesh model: curves, the blocks they bound, what is wanted.

    Arrays are converted and checked on construction and stored read-only.

    Attributes:
        ideal: ``(C,)`` float64 > 0, the ideal (size-driven) segment count of each curve.
        lower: ``(C,)`` int64 >= 1, the least count of each curve.
        upper: ``(C,)`` int64 >= ``lower``, the most count of each curve; None: no bound.
        fixed: ``(C,)`` int64, -1 where the curve is free, else its given count (given 2D
            boundary nodes), which must lie within ``[lower, upper]``; None: all free.
        blocks: per block, a 1D int64 array of the curves bounding it; a curve may appear
            twice (a seam) and then counts twice.
        parity: ``(B,)`` bool, whether the block's total must be even.
        balance: per balance group, ``(curves_plus, curves_minus)``, 1D int64 arrays; wanted:
            ``sum(n[plus]) == sum(n[minus])``, duplicates counted with multiplicity.
        balance_block: ``(G,)`` int64, the block each balance group belongs to (a submapped or
            four-sided mapped block has two groups: E == W and N == S).
        weight: ``(C,)`` float64 >= 0, the cost of one segment of deviation from ``ideal``;
            None: ``1 / ideal`` (relative deviation). Read the resolved weights from
            :attr:`weights`.
    """

    ideal: np.ndarray
    lower: np.ndarray
    upper: np.ndarray | None
    fixed: np.ndarray | None
    blocks: tuple[np.ndarray, ...]
    parity: np.ndarray
    balance: tuple[tuple[np.ndarray, np.ndarray], ...]
    balance_block: np.ndarray
    weight: np.ndarray | None = None

    def __post_init__(self) -> None:
        ideal = np.asarray(self.ideal, dtype=np.float64)
        if ideal.ndim != 1:
            raise OptionError(f"ideal must be (C,), got shape {ideal.shape}")
        C = len(ideal)
        if not np.all(np.isfinite(ideal) & (ideal > 0)):
            raise OptionError("ideal counts must be finite and > 0")
        lower = _int_vector(self.lower, "lower", C)
        if np.any(lower < 1):
            raise OptionError("lower counts must be >= 1")
        upper = None
        if self.upper is not None:
            upper = _int_vector(self.upper, "upper", C)
            if np.any(upper < lower):
                bad = int(np.flatnonzero(upper < lower)[0])
                raise OptionError(f"curve {bad}: upper {upper[bad]} < lower {lower[bad]}")
        fixed = None
        if self.fixed is not None:
            fixed = _int_vector(self.fixed, "fixed", C)
            out = (fixed != -1) & (fixed < lower)
            if upper is not None:
                out |= (fixed != -1) & (fixed > upper)
            if np.any(out):
                bad = int(np.flatnonzero(out)[0])
                raise OptionError(
                    f"curve {bad}: fixed count {fixed[bad]} outside its bounds "
                    f"[{lower[bad]}, {'inf' if upper is None else upper[bad]}]"
                )
        blocks = tuple(_index_array(b, f"blocks[{i}]", C) for i, b in enumerate(self.blocks))
        B = len(blocks)
        parity = np.asarray(self.parity)
        if parity.shape != (B,) or (B and parity.dtype != np.bool_):
            raise OptionError(
                f"parity must be a ({B},) bool array, got {parity.dtype} {parity.shape}"
            )
        parity = parity.astype(bool)
        groups = []
        for g, pair in enumerate(self.balance):
            if len(pair) != 2:
                raise OptionError(f"balance[{g}] must be (curves_plus, curves_minus)")
            groups.append(
                (
                    _index_array(pair[0], f"balance[{g}][0]", C),
                    _index_array(pair[1], f"balance[{g}][1]", C),
                )
            )
        G = len(groups)
        gblock = np.asarray(self.balance_block)
        if gblock.size == 0:
            gblock = np.zeros(0, dtype=np.int64)
        if gblock.shape != (G,) or not np.issubdtype(gblock.dtype, np.integer):
            raise OptionError(f"balance_block must be a ({G},) int array, got {gblock.shape}")
        if G and (gblock.min() < 0 or gblock.max() >= B):
            raise OptionError(f"balance_block refers to blocks outside 0..{B - 1}")
        weight = None
        if self.weight is not None:
            weight = np.asarray(self.weight, dtype=np.float64)
            if weight.shape != (C,):
                raise OptionError(f"weight must have shape ({C},), got {weight.shape}")
            if not np.all(np.isfinite(weight) & (weight >= 0)):
                raise OptionError("weights must be finite and >= 0")
        for name, val in (
            ("ideal", ideal),
            ("lower", lower),
            ("upper", upper),
            ("fixed", fixed),
            ("parity", parity),
            ("balance_block", gblock.astype(np.int64)),
            ("weight", weight),
        ):
            if val is not None:
                val.setflags(write=False)
            object.__setattr__(self, name, val)
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "balance", tuple(groups))

    @property
    def n_curves(self) -> int:
        """C, the number of curves."""
        return len(self.ideal)

    @property
    def weights(self) -> np.ndarray:
        """``(C,)`` float64 deviation weight of each curve: :attr:`weight`, or ``1 / ideal``."""
        return 1.0 / self.ideal if self.weight is None else self.weight

    @property
    def count_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lo, hi)``, two ``(C,)`` float64 arrays: the range of each count, a fixed count
        being both ends and no upper bound ``inf``."""
        lo = self.lower.astype(np.float64)
        hi = np.full(self.n_curves, np.inf) if self.upper is None else self.upper.astype(float)
        if self.fixed is not None:
            given = self.fixed != -1
            lo = np.where(given, self.fixed, lo)
            hi = np.where(given, self.fixed, hi)
        return lo, hi


@dataclass(frozen=True, eq=False)
class IntervalSolution:
    """The counts :func:`assign_intervals` chose.

    Attributes:
        counts: ``(C,)`` int64 segment count of each curve.
        balanced: ``(B,)`` bool, every balance group of the block holds exactly (True for a
            block without groups).
        objective: the weighted deviation ``sum_c w_c |n_c - ideal_c|`` of ``counts`` (the
            balance penalty left out: see ``balanced``), comparable with
            :func:`weighted_deviation` of any other counts.
        seconds: wall time of the whole call, building the program included.
    """

    counts: np.ndarray
    balanced: np.ndarray
    objective: float
    seconds: float


def _incidence(lists, n_cols: int) -> sp.csr_matrix:
    """``(len(lists), n_cols)`` CSR matrix counting how often each column appears in each list."""
    lens = np.array([len(x) for x in lists], dtype=np.int64)
    cols = np.concatenate(list(lists)) if len(lists) else np.zeros(0, dtype=np.int64)
    rows = np.repeat(np.arange(len(lists)), lens)
    m = sp.coo_matrix((np.ones(len(cols)), (rows, cols)), shape=(len(lists), n_cols))
    return m.tocsr()  # duplicates summed: a seam counts twice


def _balance_matrix(problem: IntervalProblem) -> sp.csr_matrix:
    """``(G, C)`` CSR: row g, applied to counts, is ``sum(n[plus]) - sum(n[minus])``."""
    C = problem.n_curves
    plus = _incidence([g[0] for g in problem.balance], C)
    minus = _incidence([g[1] for g in problem.balance], C)
    return (plus - minus).tocsr()


def weighted_deviation(problem: IntervalProblem, counts: np.ndarray) -> float:
    """``sum_c w_c |counts_c - ideal_c|``, the part of the objective that measures closeness.

    Args:
        problem: the problem giving ``ideal`` and the weights.
        counts: ``(C,)`` int segment counts.
    """
    counts = np.asarray(counts)
    if counts.shape != (problem.n_curves,):
        raise OptionError(f"counts must have shape ({problem.n_curves},), got {counts.shape}")
    return float(problem.weights @ np.abs(counts - problem.ideal))


def rounded_counts(problem: IntervalProblem) -> np.ndarray:
    """The trivial baseline: each ideal count rounded (halves up) and clipped to its bounds
    (given counts kept), ignoring parity and balance.

    Each curve is on its own there, so no counts within the bounds have a smaller
    :func:`weighted_deviation`: it bounds any solution's objective from below.

    Returns:
        ``(C,)`` int64 counts.
    """
    lo, hi = problem.count_bounds
    return np.clip(np.floor(problem.ideal + 0.5), lo, hi).astype(np.int64)


def _penalty(problem: IntervalProblem) -> float:
    """BIG, the cost of one unit of imbalance."""
    w = problem.weights
    wmax = float(w.max()) if len(w) and w.max() > 0 else 1.0
    return BALANCE_PENALTY * wmax * max(problem.n_curves, 1)


def _total_cost(problem: IntervalProblem, counts: np.ndarray) -> float:
    """The full objective: weighted deviation plus BIG times the total imbalance."""
    imbalance = np.abs(_balance_matrix(problem) @ counts).sum() if problem.balance else 0.0
    return weighted_deviation(problem, counts) + _penalty(problem) * float(imbalance)


def _moves(problem: IntervalProblem, step: np.ndarray, parity_of: np.ndarray):
    """Each count as ``n = r + step * y``, with the cost of ``y``'s moves.

    ``step`` is 1 for a curve whose parity is free, 2 for one held to the parity of
    ``parity_of`` (step 3 of the module docstring); ``r`` is the highest allowed count at or
    below ``ideal``, or the allowed count nearest to it. Since ``w |n - ideal|`` is convex, a
    move of ``y`` costs ``first_up`` for its first step up, ``w * step`` for every further step
    up and ``w * step`` for every step down.

    Args:
        problem: the problem.
        step: ``(C,)`` int64, 1 or 2.
        parity_of: ``(C,)`` int64, a count of the wanted parity where ``step`` is 2.

    Returns:
        ``(r, first_up, steps_down, steps_up)``, ``(C,)`` float64 each; ``steps_up`` is inf
        without an upper bound.
    """
    lo, hi = problem.count_bounds
    w, ideal = problem.weights, problem.ideal
    two = step == 2
    r = np.floor(ideal)
    r = np.where(two & (np.mod(r - parity_of, 2) != 0), r - 1, r)
    r = np.where(r < lo, np.where(two & (np.mod(lo - parity_of, 2) != 0), lo + 1, lo), r)
    hi_f = np.where(np.isfinite(hi), hi, 0.0)
    r = np.where(r > hi, np.where(two & (np.mod(hi_f - parity_of, 2) != 0), hi - 1, hi), r)
    first_up = w * (np.abs(r + step - ideal) - np.abs(r - ideal))
    return r, first_up, np.floor((r - lo) / step), np.floor((hi - r) / step)


def _solve(
    problem: IntervalProblem,
    step: np.ndarray,
    parity_of: np.ndarray,
    base: np.ndarray,
    movable: np.ndarray,
    time_limit: float,
) -> np.ndarray | None:
    """The counts ``n = r + step * y`` (:func:`_moves`) of least deviation plus imbalance, the
    curves not ``movable`` held at ``base``.

    A movable curve in no balance group is on its own: its best count is ``r`` or one step up.
    The other movable curves go to HiGHS: variables ``y`` (integer), the pieces of each move
    ``y = up1 + up2 - down`` (continuous; ``up1`` in [0, 1] the cheaper first step up) and the
    slacks ``s+``, ``s-`` of the balance groups they lie in; rows ``y - up1 - up2 + down = 0``
    and ``D n - s+ + s- = 0`` (``D`` the balance matrix). The pieces make the relaxation's cost
    the convex hull of the cost at allowed counts.

    Args:
        problem: the problem.
        step: ``(C,)`` int64, 1 or 2 (see :func:`_moves`).
        parity_of: ``(C,)`` int64, a count of the wanted parity where ``step`` is 2.
        base: ``(C,)`` int64, the counts of the curves not movable.
        movable: ``(C,)`` bool.
        time_limit: seconds HiGHS may take.

    Returns:
        ``(C,)`` int64 counts, or None where HiGHS found none within ``time_limit``.
    """
    w = problem.weights
    r, first_up, steps_down, steps_up = _moves(problem, step, parity_of)
    best = r + step * ((first_up <= 0) & (steps_up >= 1))  # halves up, as rounded_counts
    counts = np.where(movable, best, base).astype(np.float64)
    if not problem.balance:
        return counts.astype(np.int64)
    D = _balance_matrix(problem).tocsc()
    K = np.flatnonzero(movable & (np.diff(D.indptr) > 0) & ((steps_up > 0) | (steps_down > 0)))
    if not len(K):
        return counts.astype(np.int64)
    DK = D[:, K].tocsr()
    rows = np.flatnonzero(np.diff(DK.indptr) > 0)
    DK = DK[rows]
    m, G = len(K), len(rows)
    rest = counts.copy()
    rest[K] = 0
    big = _penalty(problem)
    # a tie (ideal halfway between allowed counts) leans up, as the curves on their own do
    up_cost = np.where(first_up == 0, -1e-9 * w, first_up)
    c = np.concatenate([np.zeros(m), up_cost[K], (w * step)[K], (w * step)[K], np.full(2 * G, big)])
    integrality = np.concatenate([np.ones(m), np.zeros(3 * m + 2 * G)])
    su, sd = steps_up[K], steps_down[K]
    lb = np.concatenate([-sd, np.zeros(3 * m + 2 * G)])
    ub = np.concatenate(
        [su, np.minimum(1.0, su), np.maximum(su - 1, 0), sd, np.full(2 * G, np.inf)]
    )
    eye, ident = sp.identity(m, format="csr"), sp.identity(G, format="csr")
    A = sp.vstack(
        [
            sp.hstack([eye, -eye, -eye, eye, sp.csr_matrix((m, 2 * G))]),
            sp.hstack(
                [DK @ sp.diags(step[K].astype(float)), sp.csr_matrix((G, 3 * m)), -ident, ident]
            ),
        ],
        format="csr",
    )
    b = np.concatenate([np.zeros(m), -(DK @ r[K]) - (D.tocsr()[rows] @ rest)])
    res = milp(
        c,
        integrality=integrality,
        bounds=Bounds(lb, ub),
        constraints=LinearConstraint(A, b, b),
        options={"time_limit": float(time_limit)},
    )
    if res.x is None:
        return None
    counts[K] = r[K] + step[K] * np.rint(res.x[:m])
    return counts.astype(np.int64)


def _parity_incidence(
    problem: IntervalProblem, par: np.ndarray
) -> tuple[sp.csr_matrix, np.ndarray]:
    """``(M, free)``: ``M`` the ``(P, C)`` CSR 0/1 matrix of the curves that appear an odd number
    of times in each parity block, ``free`` the ``(C,)`` bool curves whose range holds two
    integers (so either parity)."""
    M = _incidence([problem.blocks[b] for b in par], problem.n_curves)
    M.data = np.mod(M.data, 2)
    M.eliminate_zeros()
    lo, hi = problem.count_bounds
    return M, hi > lo


def _step_costs(problem: IntervalProblem, counts: np.ndarray) -> np.ndarray:
    """``(2, C)`` float64: what one segment more (row 0) or less (row 1) on each curve alone
    adds to the objective, deviation and imbalance; inf where its bounds forbid it."""
    lo, hi = problem.count_bounds
    w, ideal = problem.weights, problem.ideal
    n = counts.astype(np.float64)
    now = w * np.abs(n - ideal)
    out = np.stack(
        [
            np.where(n + 1 <= hi, w * np.abs(n + 1 - ideal) - now, np.inf),
            np.where(n - 1 >= lo, w * np.abs(n - 1 - ideal) - now, np.inf),
        ]
    )
    if problem.balance:
        D = _balance_matrix(problem)
        imb = (D @ n)[D.tocoo().row]
        dc = D.tocoo()
        for k, s in enumerate((1.0, -1.0)):
            out[k] += _penalty(problem) * np.bincount(
                dc.col, np.abs(imb + s * dc.data) - np.abs(imb), minlength=problem.n_curves
            )
    return out


def _tree_join(n_nodes: int, u, v, wts, odd: np.ndarray, absorber: int) -> np.ndarray:
    """The edges of a minimum spanning tree that pair up the odd nodes (the tree's T-join).

    Each component is rooted at ``absorber`` where it holds it, else at its lowest node; the edge
    above a node is taken when the subtree below holds an odd number of odd nodes. A root left
    odd (a component without ``absorber`` and an odd number of odd nodes) stays unpaired.

    Args:
        n_nodes: number of nodes.
        u, v, wts: ``(E,)`` edge ends (int) and weights (float, >= 0), no pair twice.
        odd: ``(n_nodes,)`` bool.
        absorber: a node that takes any parity, or -1.

    Returns:
        ``(E,)`` bool, the edges taken.
    """
    taken = np.zeros(len(u), dtype=bool)
    if not len(u):
        return taken
    # csgraph takes a stored weight as an edge; the shift keeps zero-cost edges
    graph = sp.coo_matrix((np.asarray(wts) + 1e-9, (u, v)), shape=(n_nodes, n_nodes)).tocsr()
    tree = minimum_spanning_tree(graph)
    tree = (tree + tree.T).tocsr()
    _, label = connected_components(tree, directed=False)
    _, roots = np.unique(label, return_index=True)
    if absorber >= 0:
        roots = np.r_[absorber, roots[label[roots] != label[absorber]]]
    key = np.minimum(u, v) * n_nodes + np.maximum(u, v)
    order = np.argsort(key)
    odd = odd.copy()
    for root in roots.tolist():
        bfs, pred = breadth_first_order(tree, root, directed=False, return_predecessors=True)
        nodes = bfs[1:][::-1]  # children before parents
        parents = pred[nodes]
        want = np.minimum(nodes, parents) * n_nodes + np.maximum(nodes, parents)
        edge = order[np.searchsorted(key, want, sorter=order)]
        for node, parent, e in zip(nodes.tolist(), parents.tolist(), edge.tolist()):
            if odd[node]:
                taken[e] = True
                odd[node] = False
                odd[parent] ^= True
    return taken


def _parity_paths(
    problem: IntervalProblem,
    par: np.ndarray,
    M: sp.csr_matrix,
    free: np.ndarray,
    counts: np.ndarray,
    odd: np.ndarray,
) -> np.ndarray:
    """Signed one-segment changes that pair the odd parity blocks, keeping balance if it can.

    A change of one curve flips the parity of the (one or two) parity blocks it lies in, so the
    odd blocks are joined in pairs, or to a curve in one parity block only (the absorber), by
    paths of changed curves. A path crossing a block changes two of its curves, which keeps its
    balance groups when the two lie on opposite sides with the same sign or on one side with
    opposite signs; so paths run over *ports* ``(block, curve, sign)``: a port joins the
    port of the same curve and sign in the curve's other block (the change: its deviation cost
    and the imbalance it makes in blocks without parity), the other ports of its block (the
    imbalance the pair of changes makes there) and its block's node (the imbalance of a path
    ending there). The odd blocks are paired along a minimum spanning tree of the nearest-block
    regions of one multi-source Dijkstra (Mehlhorn's approximation of the metric closure), by
    :func:`_tree_join`. Curves in three or more parity blocks are left to :func:`_gf2_flips`.

    Args:
        problem: the problem.
        par: ``(P,)`` the parity blocks; M, free: from :func:`_parity_incidence`.
        counts: ``(C,)`` int64, the counts now.
        odd: ``(P,)`` bool, the parity blocks now odd.

    Returns:
        ``(C,)`` int64, the change of each count (summed over the paths through it).
    """
    P, C = M.shape
    ports = _ports(problem, par, M, free, counts)
    if ports is None:
        return np.zeros(C, dtype=np.int64)
    u, v, wt = _port_edges(ports, odd, P)
    return _joined_changes(ports, u, v, wt, odd, P, C)


@dataclass(frozen=True)
class _Ports:
    """The ports of :func:`_parity_paths`: port ``i`` is curve ``pc[i]`` in parity block
    ``pb[i]`` (sorted by block, then curve); ``coef``/``vv``: the port's coefficient in, and
    the imbalance now of, each balance group of its block (``(S, Gmax)``); ``single``: the
    damage a change of the port's curve by +1 / -1 does to its block's groups (``(S, 2)``);
    ``change``: what a change of each curve costs outside its port blocks (``(C, 2)``)."""

    pb: np.ndarray
    pc: np.ndarray
    coef: np.ndarray
    vv: np.ndarray
    single: np.ndarray
    change: np.ndarray
    big: float


_SIGN = np.array([1.0, -1.0])


def _damage(big: float, vals: np.ndarray, change: np.ndarray) -> np.ndarray:
    """The imbalance penalty a change of the groups' values makes (summed over the last axis)."""
    return big * (np.abs(vals + change) - np.abs(vals)).sum(axis=-1)


def _ports(problem: IntervalProblem, par, M, free, counts) -> _Ports | None:
    """The ports of the free curves in at most two parity blocks (None where there are none)."""
    P, C = M.shape
    big = _penalty(problem)
    dev = _step_costs(problem, counts)
    deg = np.diff(M.tocsc().indptr)
    coo = M.tocoo()
    keep = free[coo.col] & (deg[coo.col] <= 2)
    pb, pc = coo.row[keep], coo.col[keep]
    order = np.lexsort((pc, pb))
    pb, pc = pb[order], pc[order]
    if not len(pb):
        return None
    # the balance groups of each parity block, as columns of a (P, Gmax) table
    D = _balance_matrix(problem)
    imb = D @ counts.astype(np.float64)
    pos = np.full(len(problem.blocks), -1)
    pos[par] = np.arange(P)
    gi = pos[problem.balance_block] if problem.balance else np.zeros(0, dtype=np.int64)
    gs = np.flatnonzero(gi >= 0)
    gs = gs[np.argsort(gi[gs], kind="stable")]
    first = np.searchsorted(gi[gs], np.arange(P))
    rank = np.arange(len(gs)) - first[gi[gs]]
    gmax = int(rank.max()) + 1 if len(gs) else 0
    table = np.full((P, max(gmax, 1)), -1)
    table[gi[gs], rank] = gs
    gg = table[pb]  # (S, Gmax) group ids of each port's block
    has = gg >= 0
    coef = np.zeros(gg.shape)
    vv = np.zeros(gg.shape)
    if has.any():
        coef[has] = np.asarray(D[gg[has], np.broadcast_to(pc[:, None], gg.shape)[has]]).ravel()
        vv[has] = imb[gg[has]]
    single = np.stack([_damage(big, vv, s * coef) for s in _SIGN], axis=1)  # (S, 2)
    # what a change costs outside its port blocks: all its groups less those of its ports
    at_ports = np.zeros((C, 2))
    np.add.at(at_ports, pc, single)
    return _Ports(pb, pc, coef, vv, single, dev.T - at_ports, big)


def _port_edges(ports: _Ports, odd: np.ndarray, P: int):
    """The edges ``(u, v, weight)`` of the port graph: node ``4 p + 2 s + role`` is port p with
    sign s, role 0 ("arrived in its block by this change") or 1 ("leaving its block by this
    change"); then a node per parity block, then OUT (the absorber)."""
    pb, pc, single, change = ports.pb, ports.pc, ports.single, ports.change
    S = len(pb)
    BN, OUT = 4 * S, 4 * S + P
    us, vs, ws = [], [], []
    by_curve = np.argsort(pc, kind="stable")
    cc = pc[by_curve]
    start = np.r_[True, cc[1:] != cc[:-1]]
    one = start & np.r_[start[1:], True]
    two = start & ~np.r_[start[1:], True]
    p1, p2, p0 = by_curve[two], by_curve[np.flatnonzero(two) + 1], by_curve[one]
    ends = np.flatnonzero(odd[pb])
    for k in range(2):
        fc2, fc1 = change[cc[two], k], change[cc[one], k]
        us += [4 * p1 + 2 * k + 1, 4 * p2 + 2 * k + 1, 4 * p0 + 2 * k + 1, np.full(len(p0), OUT)]
        vs += [4 * p2 + 2 * k, 4 * p1 + 2 * k, np.full(len(p0), OUT), 4 * p0 + 2 * k]
        ws += [fc2, fc2, fc1, fc1]
        us += [BN + pb[ends], 4 * ends + 2 * k]
        vs += [4 * ends + 2 * k + 1, BN + pb[ends]]
        ws += [single[ends, k], single[ends, k]]
    # crossing a block: arrived by one change, leaving by another
    bstart = np.searchsorted(pb, np.arange(P))
    bsize = np.diff(np.r_[bstart, S])
    for k in np.unique(bsize[bsize >= 2]):
        a, b = np.triu_indices(k, 1)
        base = bstart[bsize == k][:, None]
        pa, pq = (base + a).ravel(), (base + b).ravel()
        for s in range(2):
            for t in range(2):
                wpair = _damage(ports.big, ports.vv[pa], _SIGN[s] * ports.coef[pa] + _SIGN[t] * ports.coef[pq])
                us += [4 * pa + 2 * s, 4 * pq + 2 * t]
                vs += [4 * pq + 2 * t + 1, 4 * pa + 2 * s + 1]
                ws += [wpair, wpair]
    u, v, wt = np.concatenate(us), np.concatenate(vs), np.concatenate(ws)
    ok = np.isfinite(wt)
    return u[ok], v[ok], np.maximum(wt[ok], 0.0) + 1e-9


def _joined_changes(ports: _Ports, u, v, wt, odd: np.ndarray, P: int, C: int) -> np.ndarray:
    """Pair the odd blocks (and the absorber) along the port graph (Mehlhorn's metric closure,
    then :func:`_tree_join`); the change of each count along the chosen paths."""
    pc = ports.pc
    S = len(pc)
    BN, OUT, N = 4 * S, 4 * S + P, 4 * S + P + 1
    terms = np.r_[BN + np.flatnonzero(odd), OUT]
    graph = sp.coo_matrix((wt, (u, v)), shape=(N, N)).tocsr()
    dist, pred, src = dijkstra(graph, indices=terms, min_only=True, return_predecessors=True)
    # every path read backwards is a path (roles swapped): the mirror of a port node flips its
    # role bit. An edge x -> y joins the regions of src(x) and src(mirror(y)); the cheapest
    # such edge of each pair of regions gives the metric closure's edge between them
    mirror = np.where(v < BN, v ^ 1, v)
    join = (src[u] >= 0) & (src[mirror] >= 0) & (src[u] != src[mirror])
    cu, cv, cm, cw = u[join], v[join], mirror[join], wt[join]
    cost = dist[cu] + cw + dist[cm]
    tid = np.full(N, -1)
    tid[terms] = np.arange(len(terms))
    ta, tb = tid[src[cu]], tid[src[cm]]
    pair = np.minimum(ta, tb) * len(terms) + np.maximum(ta, tb)
    best = np.lexsort((cost, pair))
    best = best[np.r_[True, pair[best][1:] != pair[best][:-1]]] if len(best) else best
    odd_t = np.r_[np.ones(len(terms) - 1, dtype=bool), False]
    taken = _tree_join(len(terms), ta[best], tb[best], cost[best], odd_t, absorber=len(terms) - 1)
    delta = np.zeros(C, dtype=np.int64)

    def count_change(a: int, b: int) -> None:
        """Add the change the edge between nodes ``a`` and ``b`` makes, if it makes one."""
        a, b = min(a, b), max(a, b)
        if a < BN and (b == OUT or (b < BN and pc[a // 4] == pc[b // 4])):
            delta[pc[a // 4]] += 1 if a % 4 < 2 else -1

    for e in best[taken].tolist():
        count_change(int(cu[e]), int(cv[e]))
        for node in (int(cu[e]), int(cm[e])):  # the two tree paths back to the sources
            while pred[node] >= 0:
                count_change(node, int(pred[node]))
                node = int(pred[node])
    return delta


def _gf2_flips(
    M: sp.csr_matrix, free: np.ndarray, odd: np.ndarray, cost: np.ndarray, par: np.ndarray
) -> np.ndarray:
    """Curves whose parity to change so that no parity block is odd, by elimination over GF(2).

    Rows are the parity blocks, columns the free curves, the cheapest curves eliminated first so
    that they carry the changes.

    Returns:
        ``(C,)`` bool, the curves to change by one.

    Raises:
        MeshingError: the blocks cannot all be even; names a set of blocks whose locked curves
            sum to odd while every free curve appears in an even number of them.
    """
    P, C = M.shape
    cols = np.flatnonzero(free & (np.diff(M.tocsc().indptr) > 0))
    bit = np.full(C, -1, dtype=np.int64)
    bit[cols[np.argsort(-cost[cols], kind="stable")]] = np.arange(len(cols))  # cheapest highest
    basis: dict[int, tuple[int, bool, int]] = {}  # pivot -> (row bits, rhs, blocks combined)
    for i in range(P):
        bits = 0
        for c in M.indices[M.indptr[i] : M.indptr[i + 1]]:
            if bit[c] >= 0:
                bits |= 1 << int(bit[c])
        r, used = bool(odd[i]), 1 << i
        while bits and (bits.bit_length() - 1) in basis:
            b_bits, b_r, b_used = basis[bits.bit_length() - 1]
            bits, r, used = bits ^ b_bits, r ^ b_r, used ^ b_used
        if bits:
            basis[bits.bit_length() - 1] = (bits, r, used)
        elif r:
            blocks = sorted(int(par[j]) for j in range(P) if used >> j & 1)
            raise MeshingError(
                f"block {blocks[0]} cannot have an even segment total together with "
                f"{len(blocks) - 1} other block(s) (blocks {blocks[:8]}"
                f"{', ...' if len(blocks) > 8 else ''}): every free curve is shared by an even "
                "number of them and their fixed curves sum to odd"
            )
    x = 0
    for p in sorted(basis):
        bits, r, _ = basis[p]
        if r ^ ((bits & x).bit_count() & 1):
            x |= 1 << p
    flips = np.zeros(C, dtype=bool)
    flips[cols] = [(x >> int(bit[c])) & 1 == 1 for c in cols]
    return flips


def _near(problem: IntervalProblem, flips: np.ndarray) -> np.ndarray:
    """``(C,)`` bool: the changed curves and every curve sharing a balance group with one."""
    near = flips.copy()
    if problem.balance:
        D = _balance_matrix(problem)
        touched = np.abs(D) @ flips.astype(np.float64) > 0
        near |= np.abs(D[touched]).sum(axis=0).A1 > 0
    return near


def assign_intervals(problem: IntervalProblem, *, time_limit: float = 5.0) -> IntervalSolution:
    """Choose every curve's segment count: even parity blocks, balanced groups, near ideal.

    Runs the three steps of the module docstring, HiGHS (:func:`scipy.optimize.milp`) solving
    the integer programs.

    Args:
        problem: the curves, blocks and balance groups.
        time_limit: seconds the two integer programs may take together (HiGHS checks it
            between its own steps, so it may run somewhat over). Where HiGHS stops at the
            limit, its best solution so far is used (or, with none, the rounded counts for
            step 1 and the parity step's counts for step 3): parity and bounds always hold,
            closeness and balance may be short of the best.

    Returns:
        The counts, which blocks are balanced, the weighted deviation and the wall time.

    Raises:
        OptionError: ``time_limit`` not a positive number.
        MeshingError: the parity blocks cannot all be even; the message names the first
            offending block.
    """
    t0 = time.perf_counter()
    if not (np.isfinite(time_limit) and time_limit > 0):
        raise OptionError(f"time_limit must be a positive number of seconds, got {time_limit}")
    C, B = problem.n_curves, len(problem.blocks)
    par = np.flatnonzero(problem.parity)
    M, free = _parity_incidence(problem, par)
    lo, _ = problem.count_bounds
    locked = np.diff(M[:, free].indptr) == 0
    locked_odd = locked & (M[:, ~free] @ np.mod(lo[~free], 2) % 2 == 1)
    if np.any(locked_odd):
        raise MeshingError(
            f"block {int(par[np.argmax(locked_odd)])} has an odd segment total that no free curve "
            "can change (its curves are fixed, or free ones appear an even number of times)"
        )

    ones = np.ones(C, dtype=np.int64)
    everything = np.ones(C, dtype=bool)
    counts = _solve(problem, ones, ones, ones, everything, time_limit)
    if counts is None:
        counts = rounded_counts(problem)
    odd = (M @ counts) % 2 == 1
    if np.any(odd):
        delta = _parity_paths(problem, par, M, free, counts, odd)
        flips = delta % 2 == 1
        left = (odd + M @ flips.astype(np.int64)) % 2 == 1
        dev = _step_costs(problem, counts)
        if np.any(left):
            flips ^= _gf2_flips(M, free, left, dev.min(axis=0), par)
        # one segment up or down on each curve whose parity changes, the paths' way if allowed
        up = np.where(delta != 0, delta > 0, dev[0] <= dev[1])
        up = np.where(up, np.isfinite(dev[0]), ~np.isfinite(dev[1]))
        counts = counts + np.where(flips, np.where(up, 1, -1), 0)
        held = free & (np.diff(M.tocsc().indptr) > 0)
        remaining = time_limit - (time.perf_counter() - t0)
        if remaining > 0:
            nearby = _solve(
                problem, np.where(held, 2, 1), counts, counts, _near(problem, flips), remaining
            )
            if nearby is not None and _total_cost(problem, nearby) < _total_cost(problem, counts):
                counts = nearby
    balanced = np.ones(B, dtype=bool)
    if problem.balance:
        holds = _balance_matrix(problem) @ counts == 0
        np.logical_and.at(balanced, problem.balance_block, holds)
    return IntervalSolution(
        counts=_frozen(counts.astype(np.int64)),
        balanced=_frozen(balanced),
        objective=weighted_deviation(problem, counts),
        seconds=time.perf_counter() - t0,
    )
