"""The smoothing across face edges (:mod:`dmsh_cad.slide`): quality before and after, and its cost.

    python benchmarks/slide.py [--models NAME,...] [--csv out.csv]

Models as in ``benchmarks/surface.py`` (``samples/step`` and the corpus manifest; ``--models``
keeps those named). Each is meshed once, ``mesh_step(path, executor="serial")`` at the default
size; the pass runs last on the assembled mesh, so its ``info["slide"]`` holds the figures
before it (the mesh the pipeline gives with the pass off, :data:`dmsh_cad.slide.SLIDE_SWEEPS`
= 0) and after it: min and mean scaled Jacobian along the CAD normal (``mesh.quality()``'s),
``edge``: the mean over the quads with a node on a CAD edge or vertex, ``below``: the share
under 0.3. ``slide_s`` is the pass's time (``info["timings"]["slide"]``), ``share`` its part
of ``info["seconds"]`` (meshing, the pass included, after the STEP is read).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.append(str(ROOT))  # last: a PYTHONPATH (or installed) checkout comes first
sys.path.append(str(ROOT / "benchmarks"))

from surface import list_models  # noqa: E402

COLUMNS = [
    "model", "quads", "curve_nodes", "curve_moved", "face_nodes", "face_moved",
    "min_before", "min_after", "mean_before", "mean_after", "edge_before", "edge_after",
    "below_before", "below_after", "slide_s", "mesh_s", "share", "watertight",
]


def run(path: Path) -> dict:
    import dmsh_cad
    from dmsh_cad import slide

    mesh = dmsh_cad.mesh_step(path, executor="serial")
    s = mesh.info["slide"]
    try:
        mesh.validate(closed=True)
        tight = "y"
    except dmsh_cad.DmshError as exc:
        tight = f"n: {exc}"
    return {
        "model": path.name,
        "quads": len(mesh.quads),
        "curve_nodes": s["curve_nodes"],
        "curve_moved": s["curve_moved"],
        "face_nodes": s["face_nodes"],
        "face_moved": s["face_moved"],
        "min_before": s["min"][0],
        "min_after": s["min"][1],
        "mean_before": s["mean"][0],
        "mean_after": s["mean"][1],
        "edge_before": s["edge_mean"][0] if s["edge_mean"] else np.nan,
        "edge_after": s["edge_mean"][1] if s["edge_mean"] else np.nan,
        "below_before": s["below"][0],
        "below_after": s["below"][1],
        "slide_s": mesh.info["timings"]["slide"],
        "mesh_s": mesh.info["seconds"],
        "share": mesh.info["timings"]["slide"] / mesh.info["seconds"],
        "watertight": tight,
        "_from": slide.__file__,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", default="", help="comma- or space-separated file names or stems")
    ap.add_argument("--csv", default=None)
    args = ap.parse_args()
    names = [n for n in args.models.replace(",", " ").split() if n] or None
    rows = []
    header = (
        f"{'model':32} {'quads':>6} {'moved c/f':>11} {'min before->after':>17} "
        f"{'mean before->after':>18} {'edge before->after':>18} {'slide_s':>7} {'share':>6} wt"
    )
    for i, path in enumerate(list_models(names)):
        r = run(path)
        if i == 0:
            print(f"dmsh_cad.slide from {r['_from']}")
            print(header)
        rows.append(r)
        print(
            f"{r['model']:32} {r['quads']:6d} {r['curve_moved']:5d}/{r['face_moved']:<5d} "
            f"{r['min_before']:7.4f}->{r['min_after']:.4f} {r['mean_before']:8.4f}->{r['mean_after']:.4f} "
            f"{r['edge_before']:8.4f}->{r['edge_after']:.4f} {r['slide_s']:7.2f} {100 * r['share']:5.1f}% {r['watertight'][:1]}",
            flush=True,
        )
    if args.csv:
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, COLUMNS, extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)


if __name__ == "__main__":
    main()
