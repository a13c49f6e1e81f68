"""Surface benchmark: dmsh-cad's all-quad STEP meshes beside Gmsh's on the same CAD models.

    python benchmarks/surface.py [--models NAME,...] [--csv out.csv] [--timeout S] [--no-gmsh]
                                 [--no-regularize]

Models: every ``samples/step/*.step`` and every file that ``../shared/step-corpus/MANIFEST.tsv``
lists, each once (by file name and by content); ``--models`` keeps those whose file name or stem is
given (comma- or space-separated), or takes paths.

The code measured is whatever ``import dmsh_cad`` finds: ``PYTHONPATH=/other/checkout`` measures
that checkout (this file puts its own repository at the *end* of ``sys.path``, so it does not
shadow it); the first line printed says which one ran.

Methods, one model after the other, each on one core:

* ``dmsh``: ``mesh_step(path, workers=1)`` at the default size (1/25 of the bounding diagonal,
  refined on curved edges). Quality is ``mesh.quality()`` (scaled Jacobian along the CAD
  normal); watertight means ``mesh.validate(closed=True)`` passes (every edge in two quads, no
  inverted quad, no coincident nodes); its message is the note when it does not. ``share_*``:
  the share of the mesh's quads by planar method (``mapped``, ``agent``, ``fallback``,
  ``expert``, ``submap``) and for ``fan`` and ``cubed_sphere`` blocks, from
  ``mesh.info["blocks"]`` (a block's ``quads``, else its ``steps``; where that is 0 and the face
  has that one block only, the face's quads in ``mesh.face_ids``); ``share_other`` is any other
  method plus quads no block accounts for. The table shows mapped, agent, fallback, submap and
  the rest together (``oth%``).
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
``h`` on some surfaces); the table shows the run closest to ``N`` and the CSV's ``runs`` how
many there were. Where dmsh failed, Gmsh gets twice dmsh's default size (1/25 of the bounding diagonal) as
``h``, and no correction.

Gmsh figures: quads and leftover triangles; the CSV's ``min mean below`` from
``getElementQualities(quads, "minSJ")``, Gmsh's own figure, which is not the corner formula
(it differs on flat quads, goes far below -1 on bad ones, and, taking its normal from the
element, rates a quad flipped against its face as a good one); ``cad_min cad_mean cad_below``
(the table's ``min mean``) are the corner scaled Jacobian along the CAD normal at each corner
(``getParametrization`` + ``getNormal``, each surface's sign taken from its majority), the
definition of dmsh's figures, which fill both groups on dmsh's rows. Watertight for Gmsh means what ``validate(closed=True)`` checks that
applies: every mesh edge in exactly two elements (quads or triangles) and no quad with a
corner figure <= 0; the note (printed under the table) says which failed. ``bound`` (dmsh rows) is what the geometry
allows: ``sin`` of the sharpest corner under 90 degrees of any face (some quad at that corner
has an angle no larger), ``mesh.info["quality_bound"]``.

``irregular`` (every method): ``agents.geometry.quality.irregular_share`` of the quads, the
share of interior nodes (on no edge of one quad only) whose valence, the number of distinct
mesh edges at the node, is not 4. On a closed model every node is interior, so CAD corners of
valence 3 or 5 count too, for every method alike. Gmsh's leftover triangles are not in it
(their edges count as open, so the nodes around them are not interior).

Times are meshing only: ``mesh.info["seconds"]`` (after the STEP is read and extracted) and
``gmsh.model.mesh.generate(2)``; the CSV's ``ratio`` is dmsh's time over the row's. The CSV also has the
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
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(ROOT))  # last: a PYTHONPATH (or installed) checkout comes first

from agents.geometry.quality import irregular_share, scaled_jacobian_3d  # noqa: E402  (numpy)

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
SHARE_METHODS = ["mapped", "agent", "fallback", "expert", "submap", "fan", "cubed_sphere"]
SHARE_COLUMNS = [f"share_{m}" for m in SHARE_METHODS] + ["share_other"]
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
    "irregular",
    *SHARE_COLUMNS,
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
def run_dmsh(path: Path, size: float | None = None) -> dict:
    """mesh_step at ``size`` (None: its default size), one worker; a DmshError is a failed row."""
    import dmsh_cad
    from dmsh_cad.surface import mesh_step

    t = time.perf_counter()
    try:
        mesh = mesh_step(path, size, workers=1)
    except dmsh_cad.DmshError as exc:
        return dict(done="fail", seconds=time.perf_counter() - t, note=one_line(exc))
    except Exception as exc:  # a bug, not a refusal: still a row
        return dict(
            done="crash", seconds=time.perf_counter() - t, note=one_line(exc, type(exc).__name__)
        )
    total = time.perf_counter() - t
    q = mesh.quality()
    shares, share_note = method_shares(mesh)
    note = share_note
    try:
        mesh.validate(closed=True)
        watertight = "yes"
    except dmsh_cad.MeshingError as exc:
        watertight, note = "no", "; ".join(x for x in (one_line(exc), note) if x)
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
        irregular=irregular_share(mesh.quads),
        mean_diag=diagonal_normal_mean(mesh.points, mesh.quads),
        **shares,
        bound=mesh.info.get("quality_bound"),
        watertight=watertight,
        seconds=mesh.info["seconds"],
        load_seconds=total - mesh.info["seconds"],
        note=note,
    )


def method_shares(mesh) -> tuple[dict, str]:
    """``share_<method>`` of the mesh's quads from ``mesh.info["blocks"]``, and a note where
    the blocks do not account for every quad."""
    blocks = mesh.info.get("blocks", [])
    fids = None if mesh.face_ids is None else np.asarray(mesh.face_ids)
    per_face = Counter(b.get("face") for b in blocks)
    counts: Counter = Counter()
    for b in blocks:
        n = int(b.get("quads", b.get("steps", 0)) or 0)
        if n == 0 and fids is not None and b.get("face") is not None and per_face[b["face"]] == 1:
            n = int(np.sum(fids == b["face"]))
        counts[str(b.get("method", "?")).replace("-", "_")] += n
    total = len(mesh.quads)
    if not total:
        return {c: np.nan for c in SHARE_COLUMNS}, ""
    known = {m: counts.pop(m, 0) for m in SHARE_METHODS}
    rest = sum(counts.values())  # methods not in SHARE_METHODS
    counted = sum(known.values()) + rest
    out = {f"share_{m}": n / total for m, n in known.items()}
    out["share_other"] = (rest + max(total - counted, 0)) / total
    note = "" if counted == total else f"blocks count {counted} of {total} quads"
    return out, note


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
    quad_array = np.asarray(quad_nodes, dtype=np.int64).reshape(-1, 4)
    open_edges = edges_not_twice(quad_array, np.asarray(tri_nodes, dtype=np.int64).reshape(-1, 3))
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
        irregular=irregular_share(quad_array) if len(quad_array) else np.nan,
        mean_diag=diagonal_normal_mean(xyz, quad_array) if len(quad_array) else np.nan,
        watertight="no" if open_edges or flat or not len(tags) else "yes",
    )


def diagonal_normal_mean(points: np.ndarray, quads: np.ndarray) -> float:
    """Mean corner scaled Jacobian with each quad's normal from the cross product of its
    diagonals instead of the CAD normal (the stop hook's formula; ``benchmarks/sweep.py``)."""
    c = np.asarray(points, dtype=float)[np.asarray(quads)]
    n = np.cross(c[:, 2] - c[:, 0], c[:, 3] - c[:, 1])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    a, b = np.roll(c, -1, 1) - c, np.roll(c, 1, 1) - c
    cr = np.einsum("mkj,mj->mk", np.cross(a, b), n)
    return float((cr / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))).min(1).mean())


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


def fmt(x, spec: str, width: int) -> str:
    if x is None or x == "" or (isinstance(x, float) and not np.isfinite(x)):
        return "-".rjust(width)
    return format(x, spec).rjust(width)


# the compact table: one line per model, dmsh-cad's group then one group per Gmsh method;
# min and mean are the corner scaled Jacobian along the CAD normal for every method
DMSH_CELLS = [  # (header, key, format, width); shares in percent
    ("quads", "quads", "d", 7),
    ("min", "cad_min", ".3f", 6),
    ("mean", "cad_mean", ".3f", 6),
    ("irreg", "irregular", ".3f", 6),
    ("map%", "share_mapped", ".1f", 5),
    ("agt%", "share_agent", ".1f", 5),
    ("fb%", "share_fallback", ".1f", 5),
    ("sub%", "share_submap", ".1f", 5),
    ("oth%", "share_rest", ".1f", 5),
    ("wt", "watertight", "s", 2),
    ("sec", "seconds", ".2f", 7),
]
GMSH_CELLS = [c for c in DMSH_CELLS if not c[1].startswith("share")]
# oth% is the share columns not shown on their own
DMSH_SHOWN = {"share_mapped", "share_agent", "share_fallback", "share_submap"}
MODEL_WIDTH = 31


def header(gmsh: bool) -> list[str]:
    groups = [("dmsh-cad", DMSH_CELLS)] + [(m, GMSH_CELLS) for m in GMSH_METHODS if gmsh]
    width = lambda cells: sum(w + 1 for *_, w in cells) - 1  # noqa: E731
    top = " " * (MODEL_WIDTH + 6) + "".join(f" | {g:{width(c)}s}" for g, c in groups)
    sub = f"{'model':{MODEL_WIDTH}s} {'faces':>5s}" + "".join(
        " | " + " ".join(f"{h:>{w}s}" for h, _, _, w in c) for _, c in groups
    )
    return [top.rstrip(), sub, "-" * len(sub)]


def cells(r: dict | None, spec: list) -> str:
    if r is None:
        return " ".join("-".rjust(w) for *_, w in spec)
    meshed = r.get("done") in ("ok", "tris")
    out = []
    for _, key, f, w in spec:
        if key == "quads" and not meshed:
            out.append(f"{r.get('done', '-')[:w]:>{w}s}")
        elif key == "quads" and r.get("tris"):
            out.append(fmt(r.get("quads"), "d", w - 1) + "*")  # leftover triangles
        elif key == "watertight":
            out.append(f"{(r.get(key) or '-')[:1]:>{w}s}")
        elif key == "seconds":
            out.append(fmt(r.get(key), f, w))  # a timeout's or a failure's time too
        elif not meshed:
            out.append("-".rjust(w))
        elif key == "share_rest":
            v = [r.get(c) for c in SHARE_COLUMNS if c not in DMSH_SHOWN]
            out.append(fmt(100 * sum(v) if all(np.isfinite(x) for x in v) else np.nan, f, w))
        elif key.startswith("share_"):
            out.append(fmt(100 * r[key] if r.get(key) is not None else None, f, w))
        else:
            out.append(fmt(r.get(key), f, w))
    return " ".join(out)


def format_model(rows: list[dict], gmsh: bool) -> str:
    """One table line for a model's rows (dmsh first, then the Gmsh methods)."""
    by = {r["method"]: r for r in rows}
    first = rows[0]
    line = f"{first['model'][:MODEL_WIDTH]:{MODEL_WIDTH}s} {fmt(first.get('faces'), 'd', 5)}"
    groups = [cells(by.get("dmsh"), DMSH_CELLS)]
    groups += [cells(by.get(m), GMSH_CELLS) for m in GMSH_METHODS if gmsh]
    return line + "".join(" | " + g for g in groups)


def notes(rows: list[dict]) -> list[str]:
    """Each row's note (failures, not watertight, Gmsh warnings), one line each."""
    return [
        f"{r['model'][:MODEL_WIDTH]:{MODEL_WIDTH}s} {r['method']:8s} {r.get('done', '-'):>7s}  "
        + (f"runs {r['runs']}  " if "runs" in r else "")
        + r["note"]
        for r in rows
        if r.get("note")
    ]


def summary(rows: list[dict]) -> list[str]:
    """Per method: models done, all-quad, watertight, worst min SJ, mean irregular share, total
    time; time ratio; dmsh's quads by method over all models."""
    out = []
    for m in ["dmsh", *GMSH_METHODS]:
        rs = [r for r in rows if r["method"] == m]
        if not rs:
            continue
        ok = [r for r in rs if r["done"] in ("ok", "tris")]
        mins = [r["cad_min"] for r in ok if np.isfinite(r.get("cad_min", np.nan))]
        irr = [r["irregular"] for r in ok if np.isfinite(r.get("irregular", np.nan))]
        out.append(
            f"{m:8s} meshed {len(ok)}/{len(rs)}, all-quad {sum(r['done'] == 'ok' for r in rs)}, "
            f"watertight {sum(r.get('watertight') == 'yes' for r in rs)}, worst cadSJ "
            f"{min(mins) if mins else float('nan'):.3f}, mean irregular "
            f"{np.mean(irr) if irr else float('nan'):.3f}, time {sum(r['seconds'] for r in ok):.1f} s"
        )
        ratios = [r["ratio"] for r in rs if np.isfinite(r.get("ratio", np.nan)) and r["ratio"] > 0]
        if ratios:
            out[-1] += f", dmsh/{m} time: geometric mean {np.exp(np.mean(np.log(ratios))):.2f}"
    done = [r for r in rows if r["method"] == "dmsh" and r["done"] == "ok"]
    total = sum(r["quads"] for r in done)
    if total:
        shares = {
            c[6:]: sum(r[c] * r["quads"] for r in done) / total
            for c in SHARE_COLUMNS
            if all(np.isfinite(r.get(c, np.nan)) for r in done)
        }
        out.append(
            "dmsh     quads by method, all models: "
            + ", ".join(f"{k} {100 * v:.1f}%" for k, v in shares.items() if v > 0)
        )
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
        "--models",
        nargs="*",
        default=None,
        metavar="NAME[,NAME...]",
        help="file names, stems or paths, comma- or space-separated (default: all)",
    )
    ap.add_argument("--csv", default=None)
    ap.add_argument(
        "--timeout", type=float, default=120.0, help="seconds per Gmsh run (default 120)"
    )
    ap.add_argument(
        "--no-gmsh", action="store_true", help="dmsh-cad only (a quick look, no ratios)"
    )
    ap.add_argument(
        "--no-regularize",
        action="store_true",
        help="dmsh-cad without the cavity remeshing of its blocks (planar.REGULARIZE_METHODS = ()), for its ablation",
    )
    args = ap.parse_args(argv)
    if args.no_regularize:
        import dmsh_cad.planar

        dmsh_cad.planar.REGULARIZE_METHODS = ()
    names = [n for arg in args.models for n in arg.split(",") if n] if args.models else None
    models = list_models(names)
    if not models:
        print("no models", file=sys.stderr)
        return 1
    import dmsh_cad

    gmsh = not args.no_gmsh
    print(f"dmsh_cad from {Path(dmsh_cad.__file__).resolve().parent}")
    print(
        "min, mean: corner scaled Jacobian along the CAD normal (Gmsh's own minSJ: CSV min/mean);"
    )
    print("irreg: irregular share of interior nodes; map/agt/fb/sub/oth%: dmsh quads by method;")
    print("a Gmsh quad count with * has leftover triangles; wt: watertight\n")
    t0 = time.perf_counter()
    for line in header(gmsh):
        print(line, flush=True)
    rows = []
    for path in models:
        if not path.is_file():
            row = dict(model=path.name, method="dmsh", done="missing", seconds=0.0)
            rows.append(row)
            print(format_model([row], gmsh), flush=True)
            continue
        model_rows = bench_model(path, args.timeout, gmsh)
        rows += model_rows
        print(format_model(model_rows, gmsh), flush=True)
        if args.csv:  # after each model: a run cut short keeps what it measured
            write_csv(args.csv, rows)
    print()
    lines = notes(rows)
    if lines:
        print("notes:")
        for line in lines:
            print("  " + line)
        print()
    for line in summary(rows):
        print(line)
    print(f"total wall time {time.perf_counter() - t0:.1f} s")
    if args.csv:
        write_csv(args.csv, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
