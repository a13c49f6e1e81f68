"""A big assembly: N translated copies of a part as one compound, meshed in one mesh_step-like
call (mesh_shape), with time, peak memory and a watertightness check per part.

    python benchmarks/assembly.py                        # 100 brackets, all cores
    python benchmarks/assembly.py --copies 10 --workers 1
    python benchmarks/assembly.py --part ../shared/step-corpus/trimesh_box_sides.step --copies 1

Prints one table row per run; ``--csv`` appends it to a file. Peak memory is the largest
resident set of this process and, separately, of its largest child (pool workers), from
``getrusage``.
"""

from __future__ import annotations

import argparse
import csv
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def compound_of_copies(part: Path, copies: int, gap: float = 0.25):
    """``copies`` of the STEP part on a square grid, ``gap`` times its size apart, as one
    TopoDS_Compound (the copies share no geometry: each is a solid of its own)."""
    from OCP.BRep import BRep_Builder
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Trsf, gp_Vec
    from OCP.TopoDS import TopoDS_Compound

    import occ_bridge as ob

    shape = ob.load_step(part)
    model = ob.extract_model(shape)
    lo, hi = model.bbox
    step = (hi - lo) * (1 + gap)
    side = int(np.ceil(np.sqrt(copies)))
    comp = TopoDS_Compound()
    builder = BRep_Builder()
    builder.MakeCompound(comp)
    for k in range(copies):
        t = gp_Trsf()
        t.SetTranslation(gp_Vec(float(step[0] * (k % side)), float(step[1] * (k // side)), 0.0))
        builder.Add(comp, BRepBuilderAPI_Transform(shape, t, True).Shape())
    return comp


def parts_watertight(mesh) -> tuple[int, int]:
    """``(pieces, closed_pieces)``: the connected pieces of the mesh and how many of them are
    closed shells (every edge in exactly two quads)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    e = mesh.edges
    g = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(mesh.points),) * 2)
    _, comp = connected_components(g, directed=False)
    used = np.unique(mesh.quads)
    pieces = np.unique(comp[used])
    open_pieces = np.unique(comp[mesh.edges[mesh.edge_use != 2][:, 0]])
    return len(pieces), len(pieces) - len(open_pieces)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", default=str(ROOT / "samples/step/bracket.step"))
    ap.add_argument("--copies", type=int, default=100)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--executor", default="process")
    ap.add_argument("--size", type=float, default=None, help="default: the part's own default size")
    ap.add_argument("--progress", action="store_true", help="show the tqdm bar (blocks, rate, time left)")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)

    import dmsh_cad
    import occ_bridge as ob
    from dmsh_cad.sizing import default_size

    part = Path(args.part)
    size = args.size or default_size(ob.extract_model(ob.load_step(part)))
    t0 = time.perf_counter()
    comp = compound_of_copies(part, args.copies)
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    mesh = dmsh_cad.mesh_shape(comp, size=size, workers=args.workers, executor=args.executor, progress=args.progress, max_quads=None)
    seconds = time.perf_counter() - t0
    mesh.validate(closed=True)
    pieces, closed = parts_watertight(mesh)
    q = mesh.quality()
    self_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    row = {
        "part": part.name, "copies": args.copies, "workers": args.workers or "all", "executor": args.executor,
        "size": round(size, 4), "faces": mesh.info["faces"], "quads": q["quads"], "pieces": pieces, "closed_pieces": closed,
        "min": round(q["min"], 3), "mean": round(q["mean"], 3), "irregular": round(q["irregular"], 3),
        "seconds": round(seconds, 1), "us_per_quad": round(1e6 * seconds / q["quads"], 1),
        "peak_mb": round(self_mb), "peak_child_mb": round(child_mb), "build_s": round(t_build, 1),
        "stages": {k: round(v, 1) for k, v in mesh.info["timings"].items()},
    }
    print(" ".join(f"{k}={v}" for k, v in row.items()))
    if args.csv:
        new = not Path(args.csv).exists()
        with open(args.csv, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(row))
            if new:
                w.writeheader()
            w.writerow(row)
    return 0 if closed == pieces == args.copies else 1


if __name__ == "__main__":
    sys.exit(main())
