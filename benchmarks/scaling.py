"""Scaling: one model from about 1k to 1M quads by size; time and peak memory per quad, the
speed-up from 1 to 2 workers, the executors side by side, and quads per second against Gmsh 11
at a matched quad count.

    python benchmarks/scaling.py                                   # the bracket sample, 1k .. 1M
    python benchmarks/scaling.py --targets 1000 16000 --gmsh-max 16000 --executors serial process ray
    python benchmarks/scaling.py --csv benchmarks/results-scaling-DATE.csv

Every run is a fresh spawned process, so its peak resident memory is its own: ``peak_mb`` is
that process's (it holds the model, the blocks and the mesh) and ``workers_mb`` the largest of
its pool workers (``getrusage``); ``base_mb`` is the process after its imports and the STEP
load, before meshing, and ``kb_per_quad`` is ``(peak_mb - base_mb) / quads``: what the mesh
costs beyond the fixed start. ``us_per_quad`` is the meshing time (``info["seconds"]``, the
load excluded) per quad; ``wall_s`` includes the load. Gmsh runs with the same scaled-Jacobian
formula (benchmarks/surface.py), its size corrected until its quad count is within 15% of ours.
"""

from __future__ import annotations

import argparse
import csv
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _child(send, path: str, size: float, workers: int, executor: str, order: int) -> None:
    import resource

    import dmsh_cad
    import occ_bridge as ob

    ob.extract_model(ob.load_step(path))  # OCP loaded and the file read once: the baseline
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t = time.perf_counter()
    try:
        mesh = dmsh_cad.mesh_step(path, size=size, workers=workers, executor=executor, max_quads=None, order=order)
        mesh.validate(closed=True)
    except Exception as exc:  # a row, not a crash of the benchmark
        send.send({"error": f"{type(exc).__name__}: {exc}"[:200]})
        return
    wall = time.perf_counter() - t
    q = mesh.quality()
    send.send({
        "quads": q["quads"], "min": q["min"], "mean": q["mean"], "irregular": q["irregular"],
        "seconds": mesh.info["seconds"], "wall_s": wall, "base_mb": base,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "workers_mb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
        "stages": {k: round(v, 2) for k, v in mesh.info["timings"].items()},
    })


def run_dmsh(path: Path, size: float, workers: int, executor: str, timeout: float, order: int = 1) -> dict:
    ctx = mp.get_context("spawn")
    recv, send = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(send, str(path), size, workers, executor, order), daemon=False)
    proc.start()
    send.close()
    try:
        res = recv.recv() if recv.poll(timeout) else {"error": f"timeout after {timeout:g} s"}
    except EOFError:
        res = {"error": "the process died (out of memory?)"}
    finally:
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join()
    if "error" not in res:
        res["us_per_quad"] = 1e6 * res["seconds"] / res["quads"]
        res["kb_per_quad"] = 1024 * (res["peak_mb"] - res["base_mb"]) / res["quads"]
    return res


def size_for(path: Path, target: int, known: list[tuple[float, int]]) -> float:
    """A size giving about ``target`` quads: ``h sqrt(n / N)`` from the nearest run so far (the
    count goes as 1 / h^2 once the size is well below the part's features)."""
    h, n = min(known, key=lambda hn: abs(np.log(hn[1] / target)))
    return h * np.sqrt(n / target)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=str(ROOT / "samples/step/bracket.step"))
    ap.add_argument("--targets", type=int, nargs="+", default=[1_000, 4_000, 16_000, 64_000, 256_000, 1_000_000])
    ap.add_argument("--workers", type=int, default=2, help="workers of the size sweep")
    ap.add_argument("--speedup-at", type=int, default=64_000, help="quads at which 1 and 2 workers are compared")
    ap.add_argument("--executors", nargs="*", default=["serial", "process", "ray"], help="side by side at --speedup-at")
    ap.add_argument("--gmsh-max", type=int, default=256_000, help="Gmsh 11 up to this many quads (0: none)")
    ap.add_argument("--timeout", type=float, default=3600)
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    path = Path(args.model)

    import occ_bridge as ob
    from dmsh_cad.sizing import default_size

    h0 = default_size(ob.extract_model(ob.load_step(path)))
    first = run_dmsh(path, h0, args.workers, "process", args.timeout)
    if "error" in first:
        print(f"default size failed: {first['error']}")
        return 1
    known = [(h0, first["quads"])]
    rows = []

    def add(kind: str, size: float, workers, executor: str, res: dict) -> None:
        row = {"kind": kind, "size": round(size, 5), "workers": workers, "executor": executor}
        row.update({k: (round(v, 4) if isinstance(v, float) else v) for k, v in res.items()})
        rows.append(row)
        shown = {k: row[k] for k in ("quads", "seconds", "us_per_quad", "peak_mb", "base_mb", "kb_per_quad", "min", "mean") if k in row}
        print(kind, executor, workers, f"size={size:.4g}", shown if "error" not in row else row["error"], flush=True)

    for target in args.targets:
        h = size_for(path, target, known)
        res = run_dmsh(path, h, args.workers, "process", args.timeout)
        if "error" not in res:
            known.append((h, res["quads"]))
            h2 = size_for(path, target, known)  # one correction where the first guess was off
            if abs(np.log(res["quads"] / target)) > np.log(1.3):
                res2 = run_dmsh(path, h2, args.workers, "process", args.timeout)
                if "error" not in res2:
                    known.append((h2, res2["quads"]))
                    res, h = res2, h2
        add("sweep", h, args.workers, "process", res)
        if "error" in res:
            break
        if args.gmsh_max and res["quads"] <= args.gmsh_max:
            from benchmarks.surface import run_gmsh

            t = time.perf_counter()
            g = run_gmsh(path, "gmsh-11", res["quads"], None, args.timeout)
            g = {k: g[k] for k in ("quads", "min", "mean", "seconds", "done") if k in g}
            g["wall_s"] = time.perf_counter() - t
            if g.get("quads"):
                g["us_per_quad"] = 1e6 * g["seconds"] / g["quads"]
            add("gmsh-11", h, 1, "gmsh", g)

    h = size_for(path, args.speedup_at, known)
    for workers in (1, 2):
        add("speedup", h, workers, "process", run_dmsh(path, h, workers, "process", args.timeout))
    for ex in args.executors:
        add("executor", h, args.workers, ex, run_dmsh(path, h, args.workers, ex, args.timeout))

    if args.csv:
        keys = sorted({k for r in rows for k in r}, key=lambda k: (k != "kind", k))
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
