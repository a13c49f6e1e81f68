"""Surface benchmark: dmsh-cad's all-quad STEP meshes beside Gmsh's on the same CAD models.

    python benchmarks/surface.py [--models NAME ...] [--csv out.csv] [--timeout S]

Models: every ``samples/step/*.step`` and every file that ``../shared/step-corpus/MANIFEST.tsv``
lists, each once (by file name and by content); ``--models`` keeps those whose file name or stem is
given, or takes paths.

Methods, one model after the other, each on one core:

* ``dmsh``: ``mesh_step(path, workers=1)`` at the default size (1/25 of the bounding diagonal,
  refined on curved edges). Quality is ``mesh.quality()`` (scaled Jacobian along the CAD
  normal); watertight means ``mesh.validate(closed=True)`` passes (every edge in two quads, no
  inverted quad, no coincident nodes); its message is the note when it does not.
* ``gmsh-11``: quasi-structured quads (``Mesh.Algorithm = 11``, ``Mesh.RecombineAll = 1``).
* ``gmsh-8``: Frontal-Delaunay for quads + Blossom + full-quad subdivision
  (``Mesh.Algorithm = 8``, ``RecombineAll``, ``RecombinationAlgorithm = 1``,
  ``SubdivisionAlgorithm = 1``).

Matching the element count: both Gmsh pipelines end by splitting each element in four (the
full-quad subdivision of ``gmsh-8``; the quasi-structured pipeline of ``gmsh-11`` refines its
quad-dominant mesh the same way), so a size ``h`` gives about ``4 A / h**2`` quads. Gmsh gets
``h = 2 sqrt(A / N)``, with ``A`` the total area of the model's surfaces (``occ.getMass``) and
``N`` dmsh's quad count, as ``Mesh.MeshSizeMax``, ``Mesh.MeshSizeMin = h / 20`` and
``Mesh.MinimumCirclePoints = 8`` (16 per circle after the split, and a floor of 1/20 of the
size: dmsh's own curvature rule). ``Mesh.MeshSizeFromCurvature`` stays off: it refines planar
faces too (nist_ftc07 at ``h = 56``: 545k quads for dmsh's 102k, 124k of them on one 3567 mm2
plane), so no ``h`` matched the count. Where the quad count is off by more than 10%, Gmsh reruns
with ``h sqrt(quads / N)``, then once more with a secant step on log(quads) against log(h)
(small features make the count fall slower than ``1 / h**2``, and it is not even monotone in
``h`` on some surfaces); the table shows the run closest to ``N`` and ``runs`` how many there
were. Where dmsh failed, Gmsh gets twice dmsh's default size (1/25 of the bounding diagonal) as
``h``, and no correction.

Gmsh figures: quads and leftover triangles; ``minSJ meanSJ <0.3%`` from
``getElementQualities(quads, "minSJ")``, Gmsh's own figure, which is not the corner formula
(it differs on flat quads, goes far below -1 on bad ones, and, taking its normal from the
element, rates a quad flipped against its face as a good one); ``cadMin cadMn c<0.3%`` are the corner scaled
Jacobian along the CAD normal at each corner (``getParametrization`` + ``getNormal``, each
surface's sign taken from its majority), the definition of dmsh's figures, which fill both
groups on dmsh's rows. Watertight for Gmsh means what ``validate(closed=True)`` checks that
applies: every mesh edge in exactly two elements (quads or triangles) and no quad with a
corner figure <= 0; the note says which failed. ``bound`` (dmsh rows) is what the geometry
allows: ``sin`` of the sharpest corner under 90 degrees of any face (some quad at that corner
has an angle no larger), ``mesh.info["quality_bound"]``.

Times are meshing only: ``mesh.info["seconds"]`` (after the STEP is read and extracted) and
``gmsh.model.mesh.generate(2)``; ``dmsh/t`` is dmsh's time over the row's. The CSV also has the
load times. Each Gmsh run is a fresh spawned process (``General.NumThreads = 1``) killed after
``--timeout`` seconds, so a hang or a crash is a row, not the end of the benchmark; it never
imports OCP, whose OpenCascade would otherwise sit in one process with Gmsh's own.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.geometry.quality import scaled_jacobian_3d  # noqa: E402  (pure numpy, no OCP)

SAMPLES = ROOT / "samples" / "step"
CORPUS = ROOT.parent / "shared" / "step-corpus"
GMSH_METHODS = {  # label: (Mesh.Algorithm, full-quad subdivision option)
    "gmsh-11": (11, False),
    "gmsh-8": (8, True),
}
CIRCLE_POINTS = 8  # per full circle before the 4x split: 16 after it, as dmsh's 22.5 degree rule
MIN_FRACTION = 1 / 20  # Mesh.MeshSizeMin = h / 20: dmsh's floor on its curvature refinement
COUNT_TOLERANCE = 0.10  # rerun gmsh when its quad count is off by more than this ...
MAX_CORRECTIONS = 2  # ... at most this many times
COLUMNS = [
    "model",
    "faces",
    "method",
    "done",
    "quads",
    "tris",
    "min",
    "mean",
    "below",
    "cad_min",
    "cad_mean",
    "cad_below",
    "bound",
    "watertight",
    "seconds",
    "load_seconds",
    "ratio",
    "h",
    "runs",
    "note",
]


# -- models -----------------------------------------------------------------------------------
def list_models(names: list[str] | None) -> list[Path]:
    """Samples then the corpus manifest, filtered by ``names`` (file names, stems or paths)."""
    paths = sorted(SAMPLES.glob("*.step"))
    manifest = CORPUS / "MANIFEST.tsv"
    if manifest.is_file():
        with open(manifest, newline="") as fh:
            paths += [CORPUS / row["file"] for row in csv.DictReader(fh, delimiter="\t")]
    if names:
        wanted = {n for n in names if not Path(n).is_file()}
        paths = [p for p in paths if p.name in wanted or p.stem in wanted] + [
            Path(n) for n in names if Path(n).is_file()
        ]
    return unique(paths)


def unique(paths: list[Path]) -> list[Path]:
    """First of each file name and of each content (samples may hold copies of corpus files)."""
    out, seen = [], set()
    for p in paths:
        digest = hashlib.sha1(p.read_bytes()).hexdigest() if p.is_file() else None
        if p.name in seen or digest in seen:
            continue
        seen.update({p.name, digest} - {None})
        out.append(p)
    return out


# -- dmsh-cad ---------------------------------------------------------------------------------
def run_dmsh(path: Path) -> dict:
    """mesh_step at its default size, one worker; a DmshError is a failed row."""
    import dmsh_cad
    from dmsh_cad.surface import mesh_step

    t = time.perf_counter()
    try:
        mesh = mesh_step(path, workers=1)
    except dmsh_cad.DmshError as exc:
        return dict(done="fail", seconds=time.perf_counter() - t, note=one_line(exc))
    except Exception as exc:  # a bug, not a refusal: still a row
        return dict(
            done="crash", seconds=time.perf_counter() - t, note=one_line(exc, type(exc).__name__)
        )
    total = time.perf_counter() - t
    q = mesh.quality()
    note = ""
    try:
        mesh.validate(closed=True)
        watertight = "yes"
    except dmsh_cad.MeshingError as exc:
        watertight, note = "no", one_line(exc)
    return dict(
        done="ok",
        faces=mesh.info["faces"],
        quads=q["quads"],
        tris=0,
        min=q["min"],
        mean=q["mean"],
        below=100 * q["below_0.3"],
        cad_min=q["min"],
        cad_mean=q["mean"],
        cad_below=100 * q["below_0.3"],
        bound=mesh.info.get("quality_bound"),
        watertight=watertight,
        seconds=mesh.info["seconds"],
        load_seconds=total - mesh.info["seconds"],
        note=note,
    )


# -- gmsh (runs in a child process) -----------------------------------------------------------
def gmsh_child(
    conn, path: str, algorithm: int, subdivide: bool, h: float | None, target: int | None
) -> None:
    """One Gmsh run; sends a result dict (or an error) through ``conn``."""
    import gmsh

    gmsh.initialize([], readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.option.setNumber("Mesh.MaxNumThreads2D", 1)
        gmsh.logger.start()
        t = time.perf_counter()
        gmsh.open(path)
        load = time.perf_counter() - t
        surfaces = [tag for _, tag in gmsh.model.getEntities(2)]
        area = sum(gmsh.model.occ.getMass(2, s) for s in surfaces)
        if h is None:
            h = initial_length(area, target)
        set_options(gmsh, algorithm, subdivide, h)
        t = time.perf_counter()
        gmsh.model.mesh.generate(2)
        seconds = time.perf_counter() - t
        res = dict(faces=len(surfaces), area=area, h=h, seconds=seconds, load_seconds=load)
        res.update(gmsh_figures(gmsh, surfaces))
        warnings = [m for m in gmsh.logger.get() if m.startswith(("Warning", "Error"))]
        res["note"] = f"{len(warnings)} warnings, first: {warnings[0]}" if warnings else ""
        conn.send(res)
    except Exception as exc:  # gmsh raises bare Exceptions with its last error
        conn.send({"error": one_line(exc, "" if type(exc) is Exception else type(exc).__name__)})
    finally:
        gmsh.finalize()
        conn.close()


def initial_length(area: float, target: int | None) -> float:
    """``2 sqrt(A / N)``: both Gmsh pipelines end by splitting each element in four."""
    if target is None:
        raise ValueError("no quad count to match and no size given")
    return 2.0 * float(np.sqrt(area / target))


def set_options(gmsh, algorithm: int, subdivide: bool, h: float) -> None:
    gmsh.option.setNumber("Mesh.Algorithm", algorithm)
    gmsh.option.setNumber("Mesh.RecombineAll", 1)
    gmsh.option.setNumber("Mesh.MeshSizeMax", h)
    gmsh.option.setNumber("Mesh.MeshSizeMin", h * MIN_FRACTION)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)  # see the module docstring
    gmsh.option.setNumber("Mesh.MinimumCirclePoints", CIRCLE_POINTS)
    if subdivide:
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)
        gmsh.option.setNumber("Mesh.SubdivisionAlgorithm", 1)


def gmsh_figures(gmsh, surfaces: list[int]) -> dict:
    """Counts, Gmsh's minSJ of the quads, the CAD-normal SJ and the watertight check."""
    tags, quad_nodes = gmsh.model.mesh.getElementsByType(3)
    tri_tags, tri_nodes = gmsh.model.mesh.getElementsByType(2)
    sj = np.asarray(gmsh.model.mesh.getElementQualities(tags, "minSJ")) if len(tags) else []
    sj = np.asarray(sj, dtype=float)
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    xyz = np.zeros((int(np.max(node_tags, initial=0)) + 1, 3))
    xyz[np.asarray(node_tags, dtype=np.int64)] = np.asarray(coords, dtype=float).reshape(-1, 3)
    cad, skipped = [np.zeros(0)], []
    for s in surfaces:
        try:
            cad.append(cad_jacobian(gmsh, s, xyz))
        except Exception as exc:  # a surface Gmsh cannot project on: left out, said in the note
            skipped.append(f"{s} ({one_line(exc, width=40)})")
    cad = np.concatenate(cad)
    open_edges = edges_not_twice(
        np.asarray(quad_nodes, dtype=np.int64).reshape(-1, 4),
        np.asarray(tri_nodes, dtype=np.int64).reshape(-1, 3),
    )
    flat = int(np.sum(cad <= 0))
    why = [f"{open_edges} edges not in two elements"] if open_edges else []
    why += [f"{flat} quads with cadSJ <= 0"] if flat else []
    why += [f"cadSJ left out on surface {', '.join(skipped)}"] if skipped else []
    return dict(
        why="; ".join(why),
        quads=len(tags),
        tris=len(tri_tags),
        min=float(sj.min()) if len(sj) else np.nan,
        mean=float(sj.mean()) if len(sj) else np.nan,
        below=100 * float(np.mean(sj < 0.3)) if len(sj) else np.nan,
        cad_min=float(cad.min()) if len(cad) else np.nan,
        cad_mean=float(cad.mean()) if len(cad) else np.nan,
        cad_below=100 * float(np.mean(cad < 0.3)) if len(cad) else np.nan,
        watertight="no" if open_edges or flat or not len(tags) else "yes",
    )


def cad_jacobian(gmsh, surface: int, xyz: np.ndarray) -> np.ndarray:
    """Corner scaled Jacobian of one surface's quads along the CAD normal at each corner.

    ``xyz`` holds every node by tag: a quad of a surface may use a node that Gmsh classified
    on another entity (seen with ``gmsh-11``), so the surface's own node list is not enough.
    """
    types, _, conn = gmsh.model.mesh.getElements(2, surface)
    quads = next((c for ty, c in zip(types, conn) if ty == 3), None)
    if quads is None or not len(quads):
        return np.zeros(0)
    ids, inv = np.unique(np.asarray(quads, dtype=np.int64), return_inverse=True)
    local = inv.reshape(-1, 4)
    pts = xyz[ids]
    per_corner = surface_normals(gmsh, surface, pts)[local]
    # no normal at an apex or a pole: the normal at the quad's centre stands in
    bad = ~np.isfinite(per_corner).all(axis=2) | (np.linalg.norm(per_corner, axis=2) < 0.5)
    if bad.any():
        rows = np.flatnonzero(bad.any(axis=1))
        fix = surface_normals(gmsh, surface, pts[local[rows]].mean(axis=1))
        per_corner[rows] = np.where(bad[rows][..., None], fix[:, None, :], per_corner[rows])
    sj = scaled_jacobian_3d(pts, local, per_corner)
    return -sj if np.median(sj) < 0 else sj  # gmsh may wind a surface against its CAD normal


def surface_normals(gmsh, surface: int, xyz: np.ndarray) -> np.ndarray:
    uv = gmsh.model.getParametrization(2, surface, xyz.ravel().tolist())
    return np.asarray(gmsh.model.getNormal(surface, uv), dtype=float).reshape(-1, 3)


def edges_not_twice(quads: np.ndarray, tris: np.ndarray) -> int:
    """How many undirected edges of the quads and triangles are not used by exactly two."""
    edges = [
        np.stack([el, np.roll(el, -1, axis=1)], axis=-1).reshape(-1, 2)
        for el in (quads, tris)
        if len(el)
    ]
    if not edges:
        return 0
    _, counts = np.unique(np.sort(np.concatenate(edges), axis=1), axis=0, return_counts=True)
    return int(np.sum(counts != 2))


# -- gmsh (parent side) -----------------------------------------------------------------------
def gmsh_once(path: Path, algorithm: int, subdivide: bool, h, target, timeout: float) -> dict:
    """One Gmsh run in a spawned process, killed after ``timeout`` seconds."""
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(
        target=gmsh_child, args=(send, str(path), algorithm, subdivide, h, target), daemon=True
    )
    t = time.perf_counter()
    proc.start()
    send.close()
    try:
        if recv.poll(timeout):
            res = recv.recv()
        else:
            res = {"error": f"timeout after {timeout:g} s", "done": "timeout"}
    except EOFError:
        proc.join(5)
        res = {"error": f"gmsh process died (exit code {proc.exitcode})", "done": "crash"}
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join()
        recv.close()
    if "error" in res:
        return dict(
            done=res.get("done", "fail"), seconds=time.perf_counter() - t, note=res["error"]
        )
    res["done"] = (
        "ok" if res["tris"] == 0 and res["quads"] else ("tris" if res["quads"] else "fail")
    )
    return res


def run_gmsh(
    path: Path, label: str, target: int | None, fallback_h: float | None, timeout: float
) -> dict:
    """Gmsh with its quad count matched to ``target`` (MAX_CORRECTIONS reruns at most)."""
    algorithm, subdivide = GMSH_METHODS[label]
    res = gmsh_once(path, algorithm, subdivide, None if target else fallback_h, target, timeout)
    meshed = lambda r: r["done"] in ("ok", "tris")  # noqa: E731
    off = lambda r: abs(np.log(max(r["quads"], 1) / target))  # noqa: E731
    runs, tried, best = 1, [], res
    while target and meshed(res):
        tried.append((res["h"], res["quads"]))
        best = min(best, res, key=off) if meshed(best) else res
        if off(best) <= np.log1p(COUNT_TOLERANCE) or len(tried) > MAX_CORRECTIONS:
            break
        res = gmsh_once(path, algorithm, subdivide, next_length(tried, target), target, timeout)
        runs += 1
        if not meshed(res):
            best["note"] = "; ".join(
                x for x in (best.get("note"), f"correction run: {res['note']}") if x
            )
    best["runs"] = runs
    if best.get("why"):
        best["note"] = "; ".join(x for x in (best["why"], best.get("note")) if x)
    return best


def next_length(tried: list[tuple[float, int]], target: int) -> float:
    """The next size: ``h sqrt(n / N)`` after one run, then a secant step on log n vs log h.

    Small features and curvature cap the size in places, so the count falls slower than
    ``1 / h**2``; the secant learns the model's slope (clamped to [1, 3]; 2 where the count
    went the wrong way).
    """
    h, n = tried[-1]
    slope = 2.0
    if len(tried) > 1:
        (h0, n0), (h1, n1) = tried[-2], tried[-1]
        if h0 != h1 and n0 > 0 and n1 > 0:
            s = -np.log(n1 / n0) / np.log(h1 / h0)
            slope = float(np.clip(s, 1.0, 3.0)) if s > 0 else 2.0
    return h * (max(n, 1) / target) ** (1.0 / slope)


def default_length(path: Path) -> float | None:
    """``h`` giving dmsh's default size (1/25 of the bounding diagonal) after the split."""
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        try:
            return pool.apply_async(_bbox_diagonal, (str(path),)).get(60) * 2.0 / 25.0
        except Exception:
            return None


def _bbox_diagonal(path: str) -> float:
    import gmsh

    gmsh.initialize([], readConfigFiles=False, interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.open(path)
        b = np.array(gmsh.model.getBoundingBox(-1, -1))
        return float(np.linalg.norm(b[3:] - b[:3]))
    finally:
        gmsh.finalize()


# -- table ------------------------------------------------------------------------------------
def one_line(exc: BaseException, prefix: str = "", width: int = 90) -> str:
    text = " ".join(str(exc).split())
    return (f"{prefix}: {text}" if prefix else text)[:width]


HEAD = (
    f"{'model':31s} {'faces':>5s} {'method':8s} {'done':>7s} {'quads':>6s} {'tris':>5s} "
    f"{'minSJ':>6s} {'meanSJ':>6s} {'<0.3%':>6s} {'cadMin':>6s} {'cadMn':>6s} {'c<0.3%':>6s} {'bound':>5s} "
    f"{'wt':>3s} {'sec':>7s} {'dmsh/t':>6s} {'runs':>4s}  note"
)


def fmt(x, spec: str, width: int) -> str:
    if x is None or x == "" or (isinstance(x, float) and not np.isfinite(x)):
        return "-".rjust(width)
    return format(x, spec).rjust(width)


def format_row(r: dict) -> str:
    cells = [
        f"{r['model'][:31]:31s}",
        fmt(r.get("faces"), "d", 5),
        f"{r['method']:8s}",
        f"{r['done']:>7s}",
        fmt(r.get("quads"), "d", 6),
        fmt(r.get("tris"), "d", 5),
        *(fmt(r.get(k), ".3f", 6) for k in ("min", "mean")),
        fmt(r.get("below"), ".2f", 6),
        *(fmt(r.get(k), ".3f", 6) for k in ("cad_min", "cad_mean")),
        fmt(r.get("cad_below"), ".2f", 6),
        fmt(r.get("bound"), ".3f", 5),
        f"{r.get('watertight') or '-':>3s}",
        fmt(r.get("seconds"), ".2f", 7),
        fmt(r.get("ratio"), ".2f", 6),
        fmt(r.get("runs"), "d", 4),
    ]
    return " ".join(cells) + "  " + r.get("note", "")


def summary(rows: list[dict]) -> list[str]:
    """Per method: models done, all-quad, watertight, worst min SJ, total time; time ratio."""
    out = []
    for m in ["dmsh", *GMSH_METHODS]:
        rs = [r for r in rows if r["method"] == m]
        ok = [r for r in rs if r["done"] in ("ok", "tris")]
        mins = [r["cad_min"] for r in ok if np.isfinite(r.get("cad_min", np.nan))]
        out.append(
            f"{m:8s} meshed {len(ok)}/{len(rs)}, all-quad {sum(r['done'] == 'ok' for r in rs)}, "
            f"watertight {sum(r.get('watertight') == 'yes' for r in rs)}, worst cadSJ "
            f"{min(mins) if mins else float('nan'):.3f}, time {sum(r['seconds'] for r in ok):.1f} s"
        )
        ratios = [r["ratio"] for r in rs if np.isfinite(r.get("ratio", np.nan)) and r["ratio"] > 0]
        if ratios:
            out[-1] += f", dmsh/{m} time: geometric mean {np.exp(np.mean(np.log(ratios))):.2f}"
    return out


def write_csv(path: str, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k, "") for k in COLUMNS})


# -- main -------------------------------------------------------------------------------------
def bench_model(path: Path, timeout: float, gmsh: bool = True) -> list[dict]:
    d = run_dmsh(path)
    target = d.get("quads") if d["done"] == "ok" else None
    fallback = None if target else default_length(path)
    rows = [dict(d, method="dmsh")]
    for label in GMSH_METHODS if gmsh else ():
        g = run_gmsh(path, label, target, fallback, timeout)
        if d["done"] == "ok" and g["done"] in ("ok", "tris") and g["seconds"] > 0:
            g["ratio"] = d["seconds"] / g["seconds"]
        rows.append(dict(g, method=label))
    faces = d.get("faces") or next((r.get("faces") for r in rows if r.get("faces")), None)
    for r in rows:
        r["model"], r["faces"] = path.name, faces
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--models", nargs="*", default=None, help="file names, stems or paths (default: all)"
    )
    ap.add_argument("--csv", default=None)
    ap.add_argument(
        "--timeout", type=float, default=120.0, help="seconds per Gmsh run (default 120)"
    )
    ap.add_argument("--no-gmsh", action="store_true", help="dmsh-cad only (a quick look, no ratios)")
    args = ap.parse_args(argv)
    models = list_models(args.models)
    if not models:
        print("no models", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    print(HEAD)
    print("-" * len(HEAD), flush=True)
    rows = []
    for path in models:
        if not path.is_file():
            rows.append(dict(model=path.name, method="-", done="missing", seconds=0.0))
            print(format_row(rows[-1]), flush=True)
            continue
        for r in bench_model(path, args.timeout, not args.no_gmsh):
            rows.append(r)
            print(format_row(r), flush=True)
    print()
    for line in summary(rows):
        print(line)
    print(f"total wall time {time.perf_counter() - t0:.1f} s")
    if args.csv:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
