"""The surface pipeline: a B-rep shape to one conforming all-quad mesh, as a list of stages.

sizing (segment count per edge, parity over the face graph) -> sampling (every edge once, global
node ids; :mod:`dmsh_cad.sampling`) -> frames (each face into planar blocks, or a ready patch;
:mod:`dmsh_cad.faces`) -> mesh (the method registry per block, chunks of blocks per worker;
:mod:`dmsh_cad.meshing`) -> lift (onto the surface, re-wound, repaired in 3D;
:mod:`dmsh_cad.lift`) -> assemble (one mesh by node id; :mod:`dmsh_cad.assemble`) -> slide
(nodes of CAD edges along their curves, the face nodes beside them on their surfaces, where
the quads get better; :mod:`dmsh_cad.slide`).
``docs/architecture.md`` draws it.

``on_error="skip"`` lets a face that cannot be planned or meshed (a :class:`DmshError` or a
kernel failure for that face alone) cost only itself: the rest is meshed, and the mesh's
``info["skipped_faces"]`` says which faces are missing and why (:class:`FaceErrors`).
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Mapping
from os import PathLike
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

import occ_bridge as ob

from .assemble import Pieces, assemble
from .errors import DmshError, GeometryError, MeshingError, OptionError
from .executors import get_executor, ray_session
from .faces import FacePlan, plan_face, wrap_occ
from .layout import (
    DECOMPOSE_NAMES,
    Decompose,
    apply_layout,
    fine_fractions,
    hole_chooser_for,
    plan_layout,
)
from .lift import keep_better_whole, lift_blocks, lift_fan
from .limits import MAX_QUADS, check_max_quads, check_quads
from .mesh import QuadMesh
from .meshing import PendingBlocks, mesh_blocks
from .order2 import check_order, elevate
from .parity import fix_parity
from .planar import AUTO_ORDER, METHOD_NAMES, METHODS, Method
from .sampling import EdgeSampling, sample_edges
from .sizing import (
    SEGMENTS_PER_CIRCLE,
    LocalSizes,
    default_size,
    edge_segments,
    match_strip_sides,
    resolve_sizes,
    wire_minimum,
)
from .slide import slid

__all__ = ["mesh_step", "mesh_shape", "mesh_model", "OnError", "ON_ERROR_NAMES", "FaceErrors"]

#: what a face that cannot be planned or meshed does: fail the whole model ("raise"), or leave
#: that face out of the mesh and go on ("skip")
OnError = Literal["raise", "skip"]
ON_ERROR_NAMES: tuple[str, ...] = get_args(OnError)


def check_on_error(on_error: Any) -> None:
    """OptionError unless ``on_error`` is one of :data:`ON_ERROR_NAMES`."""
    if not isinstance(on_error, str) or on_error not in ON_ERROR_NAMES:
        raise OptionError(f"unknown on_error {on_error!r}: use {', '.join(ON_ERROR_NAMES)}")


class FaceErrors:
    """The per-face error handling of one run: with "raise" a face's error goes up as it is;
    with "skip" the face is recorded in :attr:`skipped` (face -> the error's message, on one
    line) and the stages after it leave the face out."""

    def __init__(self, on_error: OnError = "raise") -> None:
        check_on_error(on_error)
        self.skip = on_error == "skip"
        self.skipped: dict[int, str] = {}

    def run(self, face: int, fn: Callable[[], Any]) -> Any:
        """``fn()`` for ``face``; None where the face is skipped already, or (skipping) where
        ``fn`` fails with a :class:`DmshError` (not a bad option) or a kernel error."""
        if face in self.skipped:
            return None
        if not self.skip:
            return fn()
        try:
            return fn()
        except OptionError:
            raise
        except (DmshError, ob.OccError) as exc:
            self.add(face, str(exc) or type(exc).__name__)
            return None

    def add(self, face: int, reason: str) -> None:
        """Skip ``face`` (the first reason given is kept)."""
        self.skipped.setdefault(int(face), " ".join(reason.split()))


class Laps:
    """Stage timings: ``lap(name)`` records the time since the previous lap under ``name``."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self.t0 = self.t = time.perf_counter()

    def __call__(self, name: str) -> None:
        now = time.perf_counter()
        self.timings[name] = now - self.t
        self.t = now

    def total(self) -> float:
        return time.perf_counter() - self.t0


def method_order(method: str) -> list[str]:
    """The methods a block is tried with: :data:`AUTO_ORDER` for "auto", else the one named."""
    if method not in METHOD_NAMES:
        raise OptionError(f"unknown method {method!r}: use {', '.join(METHOD_NAMES)}")
    order = [m for m in AUTO_ORDER if m in METHODS] if method == "auto" else [method]
    if any(m not in METHODS for m in order):
        raise MeshingError(f"method {method!r} is not available in this build")
    return order


def size_field_counts(model: ob.BRepModel, size: float, counts: np.ndarray | None = None, max_quads: int | None = None, sizes: LocalSizes | None = None):
    """``(counts, spacing)`` the size field asks for (or the given counts, each wire made long
    enough), before parity: the graded edges' spacing with them. ``sizes``: the local sizes
    (:class:`dmsh_cad.sizing.LocalSizes`). OptionError where they would make more than
    ``max_quads`` quads (:func:`estimate_quads`), before any sampling."""
    if counts is None:
        n, spacing = edge_segments(model, size, return_spacing=True, local=sizes)
    else:
        n, spacing = wire_minimum(model, counts), {}
    check_quads(estimate_quads(model, n), max_quads)
    return n, spacing


def estimate_quads(model: ob.BRepModel, counts: np.ndarray) -> int:
    """About how many quads the segment ``counts`` make: per face its area over the square of
    its boundary's mean segment length (exact for a square grid), summed."""
    total = 0.0
    for f in model.faces:
        segs = length = 0.0
        for w in f.wires:
            for ei, _ in w:
                if not model.edges[ei].degenerate:
                    segs += float(counts[ei])
                    length += model.edges[ei].length
        if segs > 0 and length > 0:
            total += f.area / (length / segs) ** 2
    return int(round(total))


def segment_counts(model: ob.BRepModel, size: float, counts: np.ndarray | None = None, max_quads: int | None = None, sizes: LocalSizes | None = None):
    """The sizing stage without decomposition: ``(counts, spacing)``: segments per edge with
    every face's total even (strip faces' long sides matched node for node), and the graded
    edges' spacing."""
    n0, spacing = size_field_counts(model, size, counts, max_quads, sizes)
    n = fix_parity(model, n0)
    n, matched = match_strip_sides(model, n, size=size)
    if matched:
        n = fix_parity(model, n, frozen=matched)
    for e in matched:  # a strip's sides are matched node for node: evenly spaced
        spacing.pop(e, None)
    return n, spacing


def laid_out(model: ob.BRepModel, size: float, counts, decompose: str, lap, max_quads: int | None = None, errors: FaceErrors | None = None, hole_chooser=None, sizes: LocalSizes | None = None):
    """Sizing, a fine sampling, frames, decompose and intervals, then the final sampling and
    frames with the cuts applied: ``(sampling, plans, xyz, layout)`` (:mod:`dmsh_cad.layout`).
    A face ``errors`` skips on the fine sampling has an empty plan on both. ``hole_chooser``:
    who cuts the holes (:func:`dmsh_cad.layout.hole_chooser_for`; None: the geometric chooser)."""
    n0, spacing = size_field_counts(model, size, counts, max_quads, sizes)
    lap("sizing")
    fine = sample_edges(model, n0, spacing)
    fine_plans, _ = plan_faces(model, fine, size, check_parity=False, errors=errors)
    lap("fine frames")
    strips = match_strip_sides(model, n0, size=size)[::-1]
    layout = plan_layout(model, fine_plans, fine, size, decomposition=decompose, at_least=counts is not None, strips=strips, hole_chooser=hole_chooser)
    lap("decompose+intervals")
    f0 = fine_fractions(model, spacing, fine.counts)  # the fine sampling may refine edges
    fractions = {e.index: layout.fractions(e.index, f0[e.index]) for e in model.edges}
    sampling = sample_edges(model, layout.counts, spacing, fractions)
    lap("sampling")
    plans, xyz = plan_faces(model, sampling, size, errors=errors)
    plans, cut_xyz = apply_layout(model, plans, sampling, layout, base=len(xyz) - len(sampling.xyz))
    if cut_xyz:
        xyz = np.concatenate([xyz, np.array(cut_xyz)])
    lap("frames")
    return sampling, plans, xyz, layout


def plan_faces(
    model: ob.BRepModel, sampling: EdgeSampling, size: float, *, check_parity: bool = True, errors: FaceErrors | None = None
) -> tuple[list[FacePlan], np.ndarray]:
    """The frames stage over all faces: their plans, and every node's xyz (sampled nodes, then
    the virtual nodes of cuts inside faces, in face order). GeometryError where a block's
    total is odd (unless ``check_parity`` is off: a fine sampling before the counts). A face
    that ``errors`` skips (or skipped before) gets an empty plan."""
    errors = errors or FaceErrors()
    plans, virtual = [], []
    for f in model.faces:

        def planned(f=f):
            plan = plan_face(model, f.index, sampling, size, base=len(virtual))
            if check_parity and any(len(b.points) % 2 for b in plan.blocks):
                raise GeometryError(f"face {f.index} has an odd boundary node count after parity")
            return plan

        plan = errors.run(f.index, planned) or FacePlan()
        virtual.extend(plan.virtual_xyz)
        plans.append(plan)
    xyz = np.concatenate([sampling.xyz, np.array(virtual)]) if virtual else sampling.xyz
    return plans, xyz


def mesh_model(
    model: ob.BRepModel,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    executor: str = "process",
    decompose: Decompose = "auto",
    progress: Callable[[int, int], None] | None = None,
    counts: np.ndarray | None = None,
    max_quads: int | None = MAX_QUADS,
    on_error: OnError = "raise",
    sizes: LocalSizes | None = None,
    order: int = 1,
    serendipity: bool = False,
    ray_address: str | None = None,
) -> QuadMesh:
    """Mesh every face of an extracted model into one conforming all-quad mesh.

    Args:
        model: from :func:`occ_bridge.extract_model`.
        size: global target edge length (default: 1/25 of the bounding-box diagonal).
        method: as in :func:`dmsh_cad.mesh_polygon`, per block.
        workers: processes for the per-block meshing (default: all cores; 1 = serial).
        executor: where the per-block meshing runs (:data:`dmsh_cad.executors.EXECUTORS`):
            ``"process"`` (a pool of ``workers`` processes), ``"serial"`` or ``"ray"`` (the
            tasks of a Ray cluster: ``ray_address``'s, else a local instance of ``workers``
            CPUs; :func:`dmsh_cad.executors.ray_session`).
        ray_address: with ``executor="ray"``, the cluster to join (``"auto"``,
            ``"ray://head:10001"``); None starts a local instance (or uses the Ray already
            initialised in this process).
        decompose: ``"auto"`` (the best decomposition available: the geometric one until the
            hole and block agents ship), ``"geometric"`` (hole cuts and reflex splits by the
            geometric choosers, every count from one integer program with submapping;
            :mod:`dmsh_cad.layout`), ``"agent"`` ("geometric" with the holes cut by the hole
            agent: the weights of ``$DMSH_HOLE_WEIGHTS``, else ``agents/weights/hole.pt``;
            ``info["hole_agent"]`` counts the holes it cut and those that fell back to the
            geometric chooser, in the faces whose cuts were kept), or ``"none"`` (no cuts: the
            counts of the size field, parity by a T-join over the face graph, as before the
            decomposition stage).
        progress: called as ``progress(done, total)`` after each chunk of blocks.
        counts: segment count per edge to start from instead of :func:`edge_segments`
            (parity is still fixed).
        max_quads: refuse (OptionError, naming the estimate) a size or counts that would make
            more than about this many quads, before any sampling or meshing (None: no limit).
        on_error: ``"raise"`` (a face that cannot be planned or meshed fails the model) or
            ``"skip"`` (such a face is left out: its quads are missing, the rest is meshed
            as it would be; ``info["skipped_faces"]`` lists ``{face, kind, reason}``, and
            :meth:`QuadMesh.validate` knows the edges around them are open). MeshingError
            where no face could be meshed.
        sizes: local sizes beyond the global one (:class:`dmsh_cad.sizing.LocalSizes`, made
            from ``mesh_step``'s keywords by :func:`dmsh_cad.sizing.resolve_sizes`); its field
            must be bound to ``model`` already.
        order: 1 (4-node quads) or 2 (quad9, or quad8 with ``serendipity``): every mid-edge
            and centre node evaluated on the CAD curve or surface it lies on
            (:func:`dmsh_cad.order2.elevate`), a mid-edge node shared by the quads on both
            sides; the quality is then taken at the Gauss points.
        serendipity: with ``order=2``, quad8 instead of quad9.

    A size above the model's bounding-box diagonal is clamped to it
    (``info["size_clamped"]``: the size asked for and the size used).
    """
    check_order(order, serendipity)
    elevate_to = order
    order = method_order(method)
    check_executor(executor, ray_address)
    if executor == "ray":  # connect (or start) before any work: an unreachable cluster fails now
        ray_session(ray_address, workers)
    errors = FaceErrors(on_error)
    if decompose not in DECOMPOSE_NAMES:
        raise OptionError(f"unknown decompose {decompose!r}: use {', '.join(DECOMPOSE_NAMES)}")
    mesh_info: dict = {"decompose": decompose}
    chooser = hole_chooser_for(decompose)  # missing weights: refused before any work
    size = default_size(model) if size is None else size
    if not (np.isfinite(size) and size > 0):
        raise OptionError(f"size must be a positive number, got {size!r}")
    check_max_quads(max_quads)
    if size > model.diagonal:
        # coarser than the part itself: meshes fold or fail (the bracket at 2.5x its diagonal);
        # the coarsest size that is still a mesh of the part is its diagonal
        mesh_info["size_clamped"] = {"asked": float(size), "used": float(model.diagonal)}
        size = model.diagonal
    lap = Laps()
    if decompose == "none":
        n, spacing = segment_counts(model, size, counts, max_quads, sizes)
        lap("sizing+parity")
        sampling = sample_edges(model, n, spacing)
        lap("sampling")
        plans, xyz = plan_faces(model, sampling, size, errors=errors)
        lap("frames")
    else:
        sampling, plans, xyz, layout = laid_out(model, size, counts, decompose, lap, max_quads, errors, chooser, sizes)
        mesh_info.update(intervals_seconds=layout.seconds, cuts=len(layout.cuts))
        if chooser is not None:
            mesh_info["hole_agent"] = chooser.info(_kept_cuts(layout))
    blocks = [b for p in plans for b in p.blocks]
    results = mesh_blocks(blocks, order, workers=workers, executor=executor, progress=progress)
    lap("planar")
    # "auto" may want a cut face meshed whole (keep_better_whole, where its blocks' 3D minimum is
    # below KEEP_CUT_ABOVE): the faces whose planar minimum already makes that likely start in
    # the pool now and run while this process lifts the blocks (the ones not wanted are
    # stopped); any other face wanted after the lift is meshed then. Which are started early
    # changes no result, only when the work is done
    early = _likely_whole(plans, blocks, results) if decompose == "auto" else []
    spare = PendingBlocks(early, order, workers=workers, executor=executor)
    try:
        if errors.skip:
            blocks, lifted = _lift_skipping(model, blocks, results, order, xyz, plans, decompose, spare.results, errors)
        else:
            lifted = lift_blocks(model, blocks, results, order, xyz)
            if decompose == "auto":
                blocks, lifted = keep_better_whole(model, plans, blocks, lifted, order, xyz, spare.results)
    finally:
        spare.close()
    fans = [(fan, errors.run(fan.face, lambda fan=fan: lift_fan(model, fan, xyz))) for p in plans for fan in p.fans]
    lap("lift")
    pieces = Pieces(next_id=len(xyz))
    for patch in (pa for p in plans for pa in p.patches):
        if patch.face not in errors.skipped:
            pieces.add_patch(patch)
    for fan, out in fans:
        if fan.face not in errors.skipped:
            q, cn, info = out
            pieces.add(fan.face, q, cn, dict(info, made="pole split"))
    for block, (lb, info) in zip(blocks, lifted):
        if block.face not in errors.skipped:
            pieces.add_block(block, lb, info)
    mesh = assemble(model, sampling, xyz, pieces, size, errors.skipped if errors.skip else None)
    lap("assemble")
    mesh = _slid(mesh, model)
    lap("slide")
    if elevate_to == 2:
        mesh = elevate(mesh, model, serendipity=serendipity)
        lap("order 2")
    mesh.info.update(mesh_info)
    # touching bodies meshed apart (no fragment): their interface nodes coincide, unshared
    mesh.info["coincident_nodes"] = mesh.coincident_nodes()
    mesh.info["timings"] = lap.timings
    mesh.info["seconds"] = lap.total()
    return mesh


def _slid(mesh: QuadMesh, model: ob.BRepModel) -> QuadMesh:
    """The smoothing across face edges (:func:`dmsh_cad.slide.slid`; off where
    :data:`dmsh_cad.slide.SLIDE_SWEEPS` is 0). A kernel failure in it costs the pass alone: the
    mesh goes on as assembled, ``info["slide"]["error"]`` saying why."""
    try:
        return wrap_occ(lambda: slid(mesh, model))
    except GeometryError as exc:
        mesh.info["slide"] = {"error": str(exc)}
        return mesh


#: a cut face whose blocks' planar minimum is below this has its whole-face alternative started
#: before the lift (keep_better_whole compares it where the 3D minimum is below KEEP_CUT_ABOVE,
#: 0.6; the lift may lower a planar minimum): starting every cut face's alternative made the
#: pool mesh the largest faces whole beside the lift on every fine mesh (the bracket at 1M
#: quads: the lift stage 725 s of 885, none of those meshes wanted)
EARLY_WHOLE_BELOW = 0.7


def _likely_whole(plans, blocks, results) -> list:
    """The whole-face blocks worth starting before the lift (:data:`EARLY_WHOLE_BELOW`)."""
    worst: dict[int, float] = {}
    for b, r in zip(blocks, results):
        q = r[2].get("min_quality", -1.0) if r[0] is not None else -1.0
        worst[b.face] = min(worst.get(b.face, 1.0), q)
    return [p.whole for p in plans if p.whole is not None and worst.get(p.whole.face, 1.0) < EARLY_WHOLE_BELOW]


def _kept_cuts(layout) -> list[tuple[np.ndarray, list[tuple[int, int]]]]:
    """Per cut face of the layout, its fine block's points and its cuts (point pairs): the
    regions whose hole decisions the final mesh keeps ("agent" never meshes a cut face whole)."""
    out = []
    for subs in layout.faces.values():
        pairs = [ab for ab, (_c, fwd) in subs[0].cut_of.items() if fwd] if subs else []
        if pairs:
            out.append((subs[0].block.points, pairs))
    return out


def _lift_skipping(model, blocks, results, order, xyz, plans, decompose, remesh, errors: FaceErrors):
    """The lift stage (and "auto"'s whole-face comparison) face by face, for ``on_error=
    "skip"``: a face with a block that has no planar mesh, or whose lift fails, is skipped
    (a cut face whose whole-face remesh fails keeps its blocks, in either mode). The blocks and lifts of the
    faces kept, as :func:`lift_blocks` and :func:`keep_better_whole` give them."""
    for b, (xy, _q, info) in zip(blocks, results):
        if xy is None:
            errors.add(b.face, f"face {b.face} could not be meshed: {info['error']}")
    by_face: dict[int, list[int]] = {}
    for k, b in enumerate(blocks):
        if b.face not in errors.skipped:
            by_face.setdefault(b.face, []).append(k)
    out_b, out_l = [], []
    for f, ks in by_face.items():
        bs = [blocks[k] for k in ks]
        lifted = errors.run(f, lambda bs=bs, ks=ks: lift_blocks(model, bs, [results[k] for k in ks], order, xyz))
        if lifted is not None:
            out_b.extend(bs)
            out_l.extend(lifted)
    if decompose != "auto":
        return out_b, out_l
    return keep_better_whole(model, plans, out_b, out_l, order, xyz, remesh)


def _load_and_mesh(load, progress, fragment: bool = False, local: dict | None = None, **options) -> QuadMesh:
    """Load a shape (``load()`` -> :class:`occ_bridge.NamedShape`), fragment its bodies if
    asked, extract it and mesh it with ``options`` (as :func:`mesh_model`) and the local sizes
    ``local`` (:func:`dmsh_cad.sizing.resolve_sizes`' keywords); the load and fragment times go
    into ``info["timings"]``, the CAD's names onto the mesh."""
    t = time.perf_counter()
    named = wrap_occ(load)
    extra = {}
    if fragment:
        t_fragment = time.perf_counter()
        named = wrap_occ(lambda: ob.fragment_named(named))
        extra["fragment"] = time.perf_counter() - t_fragment
    model = wrap_occ(lambda: ob.extract_model(named.shape, names=named.names))
    timings = {"load": time.perf_counter() - t - extra.get("fragment", 0.0), **extra}
    if local:
        size = default_size(model) if options.get("size") is None else min(options["size"], model.diagonal)
        options["sizes"] = resolve_sizes(model, size, **local)
    mesh = _run_with_progress(model, progress, **options)
    mesh.info["timings"] = {**timings, **mesh.info["timings"]}
    mesh.info["fragment"] = bool(fragment)
    return mesh


def _run_with_progress(model, progress, **options) -> QuadMesh:
    if progress is True:
        from tqdm import tqdm

        with tqdm(total=len(model.faces), unit="block", desc="meshing") as bar:

            def tick(done, total):
                bar.total = total  # blocks: a face cut at its poles counts more than once
                bar.n = done
                bar.refresh()

            return mesh_model(model, progress=tick, **options)
    return mesh_model(model, progress=progress or None, **options)


def _check_decompose(decompose: Any) -> None:
    """Refuse, before anything is loaded, an unknown ``decompose``, and ``"agent"`` without
    the hole agent's weights (OptionError, DependencyMissing)."""
    if decompose not in DECOMPOSE_NAMES:
        raise OptionError(f"unknown decompose {decompose!r}: use {', '.join(DECOMPOSE_NAMES)}")
    hole_chooser_for(decompose)


def check_executor(executor: Any, ray_address: Any) -> None:
    """OptionError for an unknown executor, and for a ``ray_address`` without ``"ray"``."""
    get_executor(executor)
    if ray_address is not None:
        if executor != "ray":
            raise OptionError(f'ray_address is for executor="ray", not {executor!r}')
        if not isinstance(ray_address, str) or not ray_address:
            raise OptionError(f"ray_address must be a non-empty string, got {ray_address!r}")


#: mesh_step's keywords that make its LocalSizes (:func:`dmsh_cad.sizing.resolve_sizes`)
_LOCAL_KEYS = ("min_size", "max_size", "segments_per_circle", "face_sizes", "edge_sizes", "size_field")


def _checked_options(**kw) -> tuple[dict, dict]:
    """``mesh_step`` / ``mesh_shape``'s keywords checked before anything is loaded
    (OptionError, DependencyMissing), split into ``(local, options)``: the local sizes given
    (for :func:`dmsh_cad.sizing.resolve_sizes`; names and indices are checked on the model)
    and the options of :func:`mesh_model` (``fragment`` is neither: the load takes it)."""
    _check_size_and_workers(kw["size"], kw["workers"])
    check_max_quads(kw["max_quads"])
    check_on_error(kw["on_error"])
    _check_fragment(kw.pop("fragment"))
    _check_decompose(kw["decompose"])
    local = {k: kw.pop(k) for k in _LOCAL_KEYS}
    local = {k: v for k, v in local.items() if v is not None}
    for name in ("face_sizes", "edge_sizes"):
        if name in local and not isinstance(local[name], Mapping):
            raise OptionError(f"{name} must map {'faces (index or name)' if name == 'face_sizes' else 'edge indices'} to sizes, got {type(local[name]).__name__}")
    LocalSizes(
        min_size=local.get("min_size"), max_size=local.get("max_size"),
        segments_per_circle=local.get("segments_per_circle", SEGMENTS_PER_CIRCLE),
        faces=dict(local.get("face_sizes", {})), edges=dict(local.get("edge_sizes", {})), field=local.get("size_field"),
    )
    check_order(kw["order"], kw["serendipity"])
    check_executor(kw["executor"], kw["ray_address"])
    return local, kw


def _check_fragment(fragment: Any) -> None:
    if not isinstance(fragment, bool):
        raise OptionError(f"fragment must be True or False, got {fragment!r}")


def _check_size_and_workers(size: Any, workers: Any) -> None:
    """Refuse, before anything is loaded, a ``size`` that is not a finite number > 0 and
    ``workers`` that is not a whole number >= 1 (``None`` is the default of both).

    Raises:
        OptionError: naming the argument and the value given.
    """
    if size is not None and (
        isinstance(size, bool) or not isinstance(size, numbers.Real) or not (math.isfinite(size) and size > 0)
    ):
        raise OptionError(f"size must be a positive number, got {size!r}")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, numbers.Integral) or workers < 1
    ):
        raise OptionError(f"workers must be a whole number >= 1, got {workers!r}")


def mesh_shape(
    obj: Any,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    executor: str = "process",
    decompose: Decompose = "auto",
    progress: bool | Callable[[int, int], None] = False,
    max_quads: int | None = MAX_QUADS,
    on_error: OnError = "raise",
    fragment: bool = False,
    min_size: float | None = None,
    max_size: float | None = None,
    segments_per_circle: float | None = None,
    face_sizes: Mapping[int | str, float] | None = None,
    edge_sizes: Mapping[int, float] | None = None,
    size_field: Callable[[np.ndarray], np.ndarray] | None = None,
    order: int = 1,
    serendipity: bool = False,
    ray_address: str | None = None,
) -> QuadMesh:
    """All-quad surface mesh of a CadQuery Workplane/Shape/Assembly, a build123d shape or a
    TopoDS_Shape; the object's names (build123d ``label``s, an Assembly's part and
    ``addSubshape`` names: :func:`occ_bridge.load_shape_named`) go into ``face_names`` and
    ``body_names``.

    ``progress=True`` shows a tqdm bar; a callable is called as ``progress(done, total)``;
    ``fragment=True`` first cuts touching and overlapping bodies along one another in the CAD
    kernel (:func:`occ_bridge.fragment`, Gmsh's ``BooleanFragments``), so that a face two bodies
    share is meshed once, with shared nodes (the names carried onto the pieces); without it
    such an interface is meshed once per body and ``info["coincident_nodes"]`` counts the
    nodes left apart on it. ``decompose``, ``max_quads``, ``on_error`` and the rest as in
    :func:`mesh_model`.

    Local sizes (Gmsh's ``MeshSizeMin``/``MeshSizeMax``/``MeshSizeFromCurvature`` and its
    fields): ``min_size`` and ``max_size`` bound the size everywhere; ``segments_per_circle``
    (default 16) sets the curvature rule; ``face_sizes`` maps a face index, or a name of faces
    or bodies from the CAD (:attr:`QuadMesh.face_names`), to the size on its edges;
    ``edge_sizes`` maps an edge index to its size; ``size_field`` is a vectorised
    ``h(xyz) -> sizes`` (``(N, 3)`` in, ``(N,)`` out; ready ones in :mod:`dmsh_cad.fields`).
    The most specific wins (edge, then face, then field, then ``size``), sizes spread from the
    edges with the growth rule, and every block keeps an even node count
    (:class:`dmsh_cad.sizing.LocalSizes`).

    ``executor="ray"`` meshes the blocks as Ray tasks, on the cluster at ``ray_address``
    (``"auto"``, ``"ray://head:10001"``) or on a local instance; the mesh is the same as with
    ``"process"`` and ``"serial"``, bit for bit.

    ``order=2`` gives quad9 elements (``serendipity=True``: quad8), each new node on the CAD
    (:func:`dmsh_cad.order2.elevate`); ``QuadMesh.elements`` holds them, the writers write
    them (``.msh`` quad8/quad9, ``.inp`` S8R/S9R5, ``.vtu``).

    Raises:
        OptionError: ``size`` not a number > 0, ``workers`` not a whole number >= 1, an
            unknown ``on_error`` or ``decompose``, or a size that would make more than
            ``max_quads`` quads; a local size that is not a positive number, a face, edge
            or name the model does not have, a size field that fails or returns other than
            one positive size per point.
        DependencyMissing: ``decompose="agent"`` without the hole agent's weights.
    """
    local, options = _checked_options(
        size=size, method=method, workers=workers, executor=executor, decompose=decompose, max_quads=max_quads,
        on_error=on_error, fragment=fragment, min_size=min_size, max_size=max_size,
        segments_per_circle=segments_per_circle, face_sizes=face_sizes, edge_sizes=edge_sizes,
        size_field=size_field, order=order, serendipity=serendipity, ray_address=ray_address,
    )
    return _load_and_mesh(lambda: ob.load_shape_named(obj), progress, fragment, local, **options)


def mesh_step(
    path: str | PathLike,
    size: float | None = None,
    *,
    method: Method = "auto",
    workers: int | None = None,
    executor: str = "process",
    decompose: Decompose = "auto",
    progress: bool | Callable[[int, int], None] = False,
    max_quads: int | None = MAX_QUADS,
    on_error: OnError = "raise",
    fragment: bool = False,
    min_size: float | None = None,
    max_size: float | None = None,
    segments_per_circle: float | None = None,
    face_sizes: Mapping[int | str, float] | None = None,
    edge_sizes: Mapping[int, float] | None = None,
    size_field: Callable[[np.ndarray], np.ndarray] | None = None,
    order: int = 1,
    serendipity: bool = False,
    ray_address: str | None = None,
) -> QuadMesh:
    """All-quad surface mesh of every face of a STEP file.

    Returns a :class:`QuadMesh` with ``face_ids`` (the CAD face of each quad, in
    ``TopExp.MapShapes`` order), ``face_names`` and ``body_names`` (the file's names of faces
    and of solids, read through XCAF: :func:`occ_bridge.load_step_named`) and ``info`` (per
    block: face, how it was made, method, quads, quality, time; per stage timings).
    ``fragment`` and the local sizes as in :func:`mesh_shape`, the other options as in
    :func:`mesh_model`.

    Raises:
        OptionError: ``path`` not a path, ``size`` not a number > 0, ``workers`` not a whole
            number >= 1, an unknown ``on_error`` or ``decompose``, or a size that would make
            more than ``max_quads`` quads; a bad local size (as :func:`mesh_shape`).
        DependencyMissing: ``decompose="agent"`` without the hole agent's weights.
        GeometryError: ``path`` missing, a folder, or not a STEP file.
        OSError: ``path`` cannot be read.
    """
    if not isinstance(path, (str, PathLike)):
        raise OptionError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    local, options = _checked_options(
        size=size, method=method, workers=workers, executor=executor, decompose=decompose, max_quads=max_quads,
        on_error=on_error, fragment=fragment, min_size=min_size, max_size=max_size,
        segments_per_circle=segments_per_circle, face_sizes=face_sizes, edge_sizes=edge_sizes,
        size_field=size_field, order=order, serendipity=serendipity, ray_address=ray_address,
    )
    if Path(path).is_dir():
        raise GeometryError(f"{path} is a folder, not a STEP file")
    return _load_and_mesh(lambda: ob.load_step_named(path), progress, fragment, local, **options)
