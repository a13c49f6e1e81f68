"""Command line: ``python -m dmsh_cad mesh IN -o OUT``.

Every :class:`DmshError` (bad input, bad option, unmeshable region) and every ``OSError`` (a
file that cannot be read or written) ends the program with exit code 2 and a single line on
stderr. Inputs and targets are checked before any meshing; the mesh and the report are written
to temporary files beside their targets and renamed into place only when both are complete, so
nothing half-written is left on disk. An interrupt (SIGINT, Ctrl-C) ends it with exit code 130
and SIGTERM with 143, each with one line; both unwind like an exception, so the worker processes
are stopped and the temporary files removed on the way out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import _interrupt
from .errors import DisplayMissing, DmshError, GeometryError, OptionError
from .limits import MAX_QUADS

STEP_SUFFIXES = (".step", ".stp")


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line; an ``OSError`` as ``reason: file``."""
    if isinstance(exc, OSError) and exc.strerror:
        names = [os.fsdecode(n) for n in (exc.filename, exc.filename2) if n is not None]
        return f"{exc.strerror}: {' -> '.join(names)}" if names else exc.strerror
    return " ".join(str(exc).split()) or type(exc).__name__


def _check_input(path: Path) -> None:
    """Refuse an input that is missing, a folder, not a regular file, or unreadable.

    Raises:
        GeometryError: saying which.
    """
    if not path.exists():
        raise GeometryError(f"no such file: {path}")
    if path.is_dir():
        raise GeometryError(f"{path} is a folder, not a file")
    if not path.is_file():  # a FIFO or a device: reading it could block for ever
        raise GeometryError(f"{path} is not a regular file")
    try:
        with open(path, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise GeometryError(f"cannot read {path}: {exc.strerror or exc}") from exc


def _check_target(path: Path, option: str) -> None:
    """Refuse, before any meshing, a target ``option`` cannot be written to: a folder, a path
    under a regular file, a folder that takes no new file (tried with a probe file, removed at
    once). Missing folders are fine: they are made when the file is written.

    Raises:
        OptionError: saying which.
    """
    if path.is_dir():
        raise OptionError(f"{option} {path} is a folder")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OptionError(f"{option} {path}: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".dmsh_cad-probe.", dir=folder)
    except OSError as exc:
        raise OptionError(f"{option} {path}: cannot write into {folder}: {exc.strerror or exc}") from exc
    os.close(fd)
    os.unlink(probe)


def _check_mesh_suffix(path: Path) -> None:
    from .io import SUFFIXES

    if SUFFIXES.get(path.suffix.lower()) is None:
        raise OptionError(
            f"-o {path.name!r}: the suffix picks the format; supported are "
            + ", ".join(s for s, f in SUFFIXES.items() if f)
        )


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def _make_folders(folder: Path, made: list[Path]) -> None:
    """``mkdir -p folder``, appending each folder made to ``made`` (outermost first)."""
    missing = []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    for f in reversed(missing):
        f.mkdir()
        made.append(f)


def _stage(target: Path, write: Callable[[str], None], made: list[Path]) -> str:
    """Write a file through ``write(tmp)`` to a temporary name beside ``target``; the name."""
    _make_folders(target.parent, made)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        write(tmp)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.errno is not None and exc.strerror:
            # the user knows the target, not the temporary name beside it
            raise OSError(exc.errno, exc.strerror, str(target)) from exc
        raise
    return tmp


def _write_outputs(mesh, output: Path | None, report: Path | None, report_text: str) -> None:
    """Write the mesh and the report, each complete before either is renamed into place.

    The report's histogram (:func:`histogram_path`) is staged with them. On a failure before
    the renames, the temporary files and the folders made for them are removed and nothing the
    user had is touched. The one failure left after that, a rename after the first, keeps the
    files renamed so far (each is complete) and says which.
    """
    from .io import default_file_mode

    def write_report(tmp: str) -> None:
        with open(tmp, "w") as fh:
            fh.write(report_text)
        os.chmod(tmp, default_file_mode())  # mkstemp makes 0600; give the file the usual mode

    made: list[Path] = []
    staged: list[tuple[str, Path, str]] = []
    try:
        if output is not None:
            staged.append((_stage(output, mesh.write, made), output, "the mesh"))
        if report is not None:
            staged.append((_stage(report, write_report, made), report, "the report"))
            hist = histogram_path(report)
            staged.append((_stage(hist, lambda tmp: _write_histogram(mesh, tmp), made), hist, "the report's histogram"))
        tmp, target, _ = staged[0]
        os.replace(tmp, target)
        staged.pop(0)
    except BaseException:
        for tmp, _, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        for folder in reversed(made):
            try:
                folder.rmdir()
            except OSError:
                pass
        raise
    written = [str(output if output is not None else report)]
    while staged:
        tmp, target, what = staged.pop(0)
        try:
            os.replace(tmp, target)
        except BaseException as exc:
            for t in [tmp] + [t for t, _, _ in staged]:
                if os.path.exists(t):
                    os.unlink(t)
            if isinstance(exc, OSError):
                raise DmshError(f"wrote {', '.join(written)}, but not {what} {target}: {_one_line(exc)}") from exc
            raise
        written.append(str(target))


def histogram_path(report: Path) -> Path:
    """Where ``--report`` puts its histogram: beside it, ``.png`` for its suffix."""
    hist = report.with_suffix(".png")
    return hist if hist != report else report.with_name(report.stem + ".histogram.png")


def _write_histogram(mesh, tmp: str) -> None:
    from .viz import histogram

    histogram(mesh, tmp)


def _sizes(pairs: list[str] | None, option: str, names: bool) -> dict | None:
    """``--face-size K=V`` values as ``{key: size}`` (K an index, or a name where ``names``);
    OptionError naming the option for anything else."""
    if not pairs:
        return None
    out: dict = {}
    for pair in pairs:
        key, eq, value = pair.rpartition("=")
        try:
            h = float(value)
        except ValueError:
            h = float("nan")
        if not eq or not key or not (math.isfinite(h) and h > 0):
            raise OptionError(f"{option} {pair!r}: give KEY=SIZE with a positive size, KEY a {'face index or name' if names else 'edge index'}")
        if key.isdigit():
            out[int(key)] = h
        elif names:
            out[key] = h
        else:
            raise OptionError(f"{option} {pair!r}: edges are given by index (dmsh-cad info lists them)")
    return out


def _local_options(args) -> dict:
    """The local size options given on the command line, as ``mesh_step``'s keywords."""
    local = {
        "min_size": args.min_size,
        "max_size": args.max_size,
        "segments_per_circle": args.segments_per_circle,
        "face_sizes": _sizes(args.face_size, "--face-size", names=True),
        "edge_sizes": _sizes(args.edge_size, "--edge-size", names=False),
    }
    for flag, v in (("--min-size", local["min_size"]), ("--max-size", local["max_size"]), ("--segments-per-circle", local["segments_per_circle"])):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise OptionError(f"{flag} must be a positive number, got {v}")
    return {k: v for k, v in local.items() if v is not None}


def _load(path: Path, size: float | None, method: str, workers: int | None = None, bar=False, executor="process", decompose="auto", max_quads=MAX_QUADS, on_error="raise", fragment=False, local: dict | None = None, order: int = 1, serendipity: bool = False, ray_address: str | None = None):
    from .io import read_domain
    from .planar import mesh_polygon

    suffix = path.suffix.lower()
    if suffix == ".json":
        if local:
            flags = ", ".join("--" + k.replace("_", "-").replace("sizes", "size") for k in local)
            raise OptionError(f"{flags}: local sizes are for STEP input; a .json domain takes --size only")
        if order != 1:
            raise OptionError("--order 2 is for STEP input: a .json domain is meshed with 4-node quads")
        outer, holes = read_domain(path)
        return mesh_polygon(outer, holes, size=size, method=method, decompose=decompose, max_quads=max_quads)
    if suffix in STEP_SUFFIXES:
        from .surface import mesh_step

        return mesh_step(path, size, method=method, workers=workers, executor=executor, decompose=decompose, progress=bar, max_quads=max_quads, on_error=on_error, fragment=fragment, order=order, serendipity=serendipity, ray_address=ray_address, **(local or {}))
    raise GeometryError(
        f"unsupported input {path.name!r}: expected a STEP file (.step, .stp) or a .json 2D domain"
    )


def _summary(mesh, seconds: float) -> str:
    q = mesh.quality()
    methods = sorted({b["method"] for b in mesh.info.get("blocks", [])})
    stages = "".join(f"\n  {k:14s} {v:7.3f}s" for k, v in mesh.info.get("timings", {}).items())
    faces = f"faces {mesh.info['faces']}  " if "faces" in mesh.info else ""
    bound = mesh.info.get("quality_bound", 1.0)
    # a sharp CAD corner caps the minimum: say so where it matters
    limit = f"(sharpest CAD corner allows {bound:.3f})  " if bound < 0.3 else ""
    if clamp := mesh.info.get("size_clamped"):
        limit += f"(size {clamp['asked']:g} is larger than the part: used {clamp['used']:g})  "
    skipped = ""
    if sk := mesh.info.get("skipped_faces"):
        # --on-error skip: which faces are missing from the mesh, and why
        listed = "; ".join(f"{s['face']} ({s['kind']}: {s['reason']})" for s in sk)
        skipped = f"\n  skipped {len(sk)} face{'s' if len(sk) != 1 else ''}: {listed}"
    if apart := mesh.info.get("coincident_nodes"):
        # touching bodies, each meshed on its own: the interface is not shared
        skipped += f"\n  {apart} coincident nodes left apart (touching bodies?): --fragment shares their interface"
    return (
        f"{faces}nodes {len(mesh.points)}  {'quads' if mesh.order == 1 else mesh.cell_type} {q['quads']}  "
        f"scaled Jacobian min {q['min']:.3f} mean {q['mean']:.3f}  {limit}"
        f"below 0.3: {100 * q['below_0.3']:.1f}%  irregular {q['irregular']:.3f}  methods {','.join(methods)}  "
        f"time {seconds:.2f}s" + skipped + stages
    )


def _cmd_mesh(args) -> int:
    t0 = time.perf_counter()
    path = Path(args.input)
    output = Path(args.output) if args.output else None
    report = Path(args.report) if args.report else None
    # everything that can be refused is refused here, before any meshing
    _check_input(path)
    if args.workers is not None and args.workers < 1:
        raise OptionError(f"--workers must be 1 or more, got {args.workers}")
    if args.max_quads < 0:
        raise OptionError(f"--max-quads must be 0 (no limit) or more, got {args.max_quads}")
    if output is not None:
        _check_mesh_suffix(output)
        _check_target(output, "-o")
    if report is not None:
        _check_target(report, "--report")
        _check_target(histogram_path(report), "--report's histogram")
        for other, what in ((path, "input"), (output, "mesh")):
            for mine in (report, histogram_path(report)):
                if other is not None and _same_file(mine, other):
                    raise OptionError(f"--report {report} would overwrite the {what} ({mine})")
    max_quads = None if args.max_quads == 0 else args.max_quads
    local = _local_options(args)
    if args.ray_address is not None and args.executor != "ray":
        raise OptionError("--ray-address is for --executor ray")
    if args.serendipity and args.order != 2:
        raise OptionError("--serendipity (quad8) needs --order 2")
    if args.order == 2 and output is not None and output.suffix.lower() in (".obj", ".ply"):
        raise OptionError(f"-o {output.name}: {output.suffix} holds first-order polygons only; a second-order mesh goes to .msh, .inp, .vtu, .vtk or .xdmf")
    mesh = _load(path, args.size, args.method, args.workers, bar=sys.stderr.isatty(), executor=args.executor, decompose=args.decompose, max_quads=max_quads, on_error=args.on_error, fragment=args.fragment, local=local, order=args.order, serendipity=args.serendipity, ray_address=args.ray_address)
    mesh.validate()
    seconds = time.perf_counter() - t0
    report_text = ""
    if report is not None:
        rep = {"quality": mesh.quality(), "info": mesh.info, "seconds": seconds}
        report_text = json.dumps(rep, indent=2, default=float)
    if output is not None or report is not None:
        _write_outputs(mesh, output, report, report_text)
    print(_summary(mesh, seconds))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .executors import EXECUTORS
    from .layout import DECOMPOSE_NAMES
    from .planar import METHOD_NAMES
    from .surface import ON_ERROR_NAMES

    p = argparse.ArgumentParser(prog="dmsh_cad", description="All-quad meshes of CAD models.")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("mesh", help="mesh a STEP file (.step, .stp) or a 2D domain (.json)")
    m.add_argument("input")
    m.add_argument("-o", "--output", help="mesh file; the suffix picks the format")
    m.add_argument("--size", type=float, default=None, help="target edge length")
    m.add_argument(
        "--method", default="auto", choices=METHOD_NAMES
    )
    m.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    m.add_argument(
        "--max-quads", type=int, default=MAX_QUADS,
        help=f"refuse a size that would make more than about this many quads (default {MAX_QUADS:,}; 0: no limit)",
    )
    m.add_argument(
        "--executor", default="process", choices=sorted(EXECUTORS), help="where blocks are meshed"
    )
    m.add_argument(
        "--ray-address", default=None, metavar="ADDRESS",
        help="with --executor ray: the cluster to join (auto, ray://head:10001); default a local Ray instance",
    )
    m.add_argument(
        "--decompose", default="auto", choices=DECOMPOSE_NAMES,
        help="cut faces (or a 2D domain) into blocks: auto = geometric for now; agent = holes cut "
        "by the hole agent (agents/weights/hole.pt, or $DMSH_HOLE_WEIGHTS); none = no cuts",
    )
    m.add_argument(
        "--on-error", default="raise", choices=ON_ERROR_NAMES,
        help="a face that cannot be meshed: raise = fail (exit 2); skip = mesh the rest and list it",
    )
    m.add_argument(
        "--fragment", action="store_true",
        help="cut touching or overlapping bodies along one another first: their interface is meshed once, shared",
    )
    m.add_argument(
        "--order", type=int, default=1, choices=[1, 2],
        help="2: second-order quads (quad9; with --serendipity quad8), every new node on the CAD",
    )
    m.add_argument("--serendipity", action="store_true", help="with --order 2: quad8 (no centre node) instead of quad9")
    m.add_argument("--min-size", type=float, default=None, help="smallest edge length anywhere (default: --size / 20)")
    m.add_argument("--max-size", type=float, default=None, help="largest edge length anywhere")
    m.add_argument(
        "--segments-per-circle", type=float, default=None,
        help="segments of a full circle at most: the curvature rule (default 16)",
    )
    m.add_argument(
        "--face-size", action="append", metavar="FACE=SIZE",
        help="edge length on a face's edges; FACE an index (dmsh-cad info) or a name of faces or bodies in the STEP; repeatable",
    )
    m.add_argument("--edge-size", action="append", metavar="EDGE=SIZE", help="edge length on one edge (by index); repeatable")
    m.add_argument("--report", help="write a JSON quality report here, and its histogram of the scaled Jacobian beside it (.png)")
    m.set_defaults(func=_cmd_mesh)
    v = sub.add_parser("view", help="show a mesh (STEP, .json domain or mesh file) in PyVista")
    v.add_argument("input")
    v.add_argument("--screenshot", help="render off-screen to this PNG instead of a window")
    v.add_argument("--color", choices=["quality", "face"], default="quality")
    v.add_argument("--size", type=float, default=None)
    v.add_argument("--worst", type=int, default=None, metavar="N", help="draw the N worst quads in red and frame them")
    v.add_argument("--histogram", metavar="FILE.png", help="also write a PNG histogram of the scaled Jacobian")
    v.set_defaults(func=_cmd_view)
    i = sub.add_parser("info", help="list the faces, surface types and edges of a STEP file")
    i.add_argument("input")
    i.set_defaults(func=_cmd_info)
    return p


def _cmd_view(args) -> int:
    from .io import SUFFIXES, read
    from .viz import SCREENSHOT_SUFFIXES, histogram, show, window_unavailable

    path = Path(args.input)
    _check_input(path)
    if args.screenshot:
        shot = Path(args.screenshot)
        if shot.suffix.lower() not in SCREENSHOT_SUFFIXES:
            raise OptionError(
                f"--screenshot {shot.name!r}: the suffix picks the format; supported are "
                + ", ".join(SCREENSHOT_SUFFIXES)
            )
        _check_target(shot, "--screenshot")
    elif reason := window_unavailable():
        raise DisplayMissing(f"{reason}: use --screenshot FILE.png to render off-screen")
    if args.worst is not None and args.worst < 1:
        raise OptionError(f"--worst must be 1 or more, got {args.worst}")
    if args.histogram:
        hist = Path(args.histogram)
        if hist.suffix.lower() != ".png":
            raise OptionError(f"--histogram {hist.name!r}: a histogram is a .png")
        _check_target(hist, "--histogram")
    if path.suffix.lower() in SUFFIXES:
        mesh = read(path)
    else:
        mesh = _load(path, args.size, "auto")
    if args.histogram:
        histogram(mesh, args.histogram)
        print(f"wrote {args.histogram}")
    show(mesh, color=args.color, screenshot=args.screenshot, title=f"dmsh_cad view {path.name}", worst=args.worst)
    if args.screenshot:
        print(f"wrote {args.screenshot}")
    return 0


def _cmd_info(args) -> int:
    import occ_bridge as ob

    path = Path(args.input)
    _check_input(path)
    try:
        named = ob.load_step_named(path)
        model = ob.extract_model(named.shape, names=named.names)
    except ob.OccError as exc:
        raise GeometryError(str(exc)) from exc
    kinds: dict[str, int] = {}
    for f in model.faces:
        kinds[f.surface] = kinds.get(f.surface, 0) + 1
    print(
        f"{path.name}: {len(model.faces)} faces, {len(model.edges)} edges, "
        f"{len(model.vertices)} vertices, bounding box {np.round(model.bbox, 4).tolist()}"
    )
    print("surfaces: " + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
    seams = sum(e.seam for e in model.edges)
    deg = sum(e.degenerate for e in model.edges)
    free = sum(len(e.faces) == 1 and not e.seam for e in model.edges)
    print(f"edges: {seams} seams, {deg} degenerate, {free} open (one face)")
    if model.names.bodies:
        print("bodies: " + ", ".join(f"{k} ({len(v)} faces)" for k, v in sorted(model.names.bodies.items())))
    for f in model.faces:
        name = model.names.faces.get(f.index)
        print(
            f"  face {f.index:4d} {f.surface:10s} {'REVERSED' if f.reversed else 'FORWARD ':8s} "
            f"wires {len(f.wires)} edges {sum(len(w) for w in f.wires)} area {f.area:.4g}"
            + (f"  name {name!r}" if name else "")
        )
    return 0


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, like an interrupt, so that the same clean-up runs
    (worker processes stopped, temporary files removed)."""


#: exit codes of a run stopped by a signal: 128 + the signal's number, as a shell reports it
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


def _interrupt_in(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt ``exc`` is, or was raised from or while handling (an extension module
    interrupted in its import says ``ImportError: initialization failed``); a bare interrupt
    when SIGINT arrived and the chain lost it (numpy's import does); None if none."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return KeyboardInterrupt() if _interrupt.received() else None


def main(argv: list[str] | None = None) -> int:
    previous_int = _interrupt.install()
    try:
        return _main(argv)
    finally:
        _interrupt.restore(previous_int)


def _main(argv: list[str] | None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except BaseException as exc:  # while the subcommands' modules load
        if _interrupt_in(exc) is None:
            raise
        print("dmsh_cad: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
        installed = True
    except ValueError:  # not the main thread: signals are the caller's business
        installed = False
    try:
        return args.func(args)
    except BaseException as exc:
        if (stop := _interrupt_in(exc)) is not None:
            terminated = isinstance(stop, Terminated)
            print(f"dmsh_cad: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
            return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
        if isinstance(exc, (DmshError, OSError)):
            print(f"dmsh_cad: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        raise
    finally:
        if installed:  # previous None: a handler set outside Python; the default is nearest
            signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


if __name__ == "__main__":
    sys.exit(main())
