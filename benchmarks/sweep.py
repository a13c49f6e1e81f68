"""Quality against quad count: dmsh-cad and Gmsh 11 on one model at several sizes, each pair at a
matched quad count.

    python benchmarks/sweep.py [--model bracket.step] [--factors 1,0.8,0.6,0.45,0.35,0.25] [--csv out.csv]

dmsh-cad meshes the model at ``factor`` times its default size (1/25 of the bounding diagonal),
one worker; Gmsh 11 (quasi-structured quads) then gets its size matched to that quad count exactly
as in ``benchmarks/surface.py`` (``run_gmsh``: ``Mesh.MeshSizeMax h``, ``MeshSizeMin h / 20``,
``MinimumCirclePoints 8``, curvature sizing off, one thread, up to two corrections of ``h``).
One size says little on its own: Gmsh 11's quad count is not monotone in ``h`` and, on the
bracket, does not fall below about 1760 quads whatever the size, so its quality at dmsh's
default count is a coarse mesh's. The table gives both tools along a range of counts.

Columns, per tool: quads, min and mean corner scaled Jacobian along the CAD normal
(DESIGN.md), ``mean*`` the same with the normal of each quad from its diagonals instead (the
formula the stop hook prints: on a planar face the two agree, on curved ones they differ by a few
thousandths), the irregular share of interior nodes, seconds of meshing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_csv import write_rows  # noqa: E402
from surface import list_models, run_dmsh, run_gmsh  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="bracket.step")
    ap.add_argument("--factors", default="1,0.8,0.6,0.45,0.35,0.25", help="sizes as multiples of the default")
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    paths = list_models([args.model])
    if not paths:
        print(f"no model {args.model}", file=sys.stderr)
        return 1
    path = paths[0]
    import occ_bridge as ob
    from dmsh_cad.sizing import default_size

    default = default_size(ob.extract_model(ob.load_step(path)))
    factors = [float(f) for f in args.factors.split(",") if f]
    print(f"{path.name}: default size {default:.3f}; corner scaled Jacobian along the CAD normal "
          "(mean*: along each quad's own normal)\n")
    head = f"{'quads':>6} {'min':>6} {'mean':>6} {'mean*':>6} {'irreg':>6} {'sec':>6}"
    print(f"{'factor':>6} {'size':>6} | dmsh-cad: {head} | gmsh-11:  {head} {'h':>6}")
    rows = []
    for f in factors:
        d = run_dmsh(path, f * default)
        g = run_gmsh(path, "gmsh-11", d.get("quads"), 2 * f * default, args.timeout) if d["done"] == "ok" else {}
        rows.append((f, d, g))
        print(f"{f:>6.2f} {f * default:>6.3f} | {'':9s} {cells(d)} | {'':9s} {cells(g)} {g.get('h', np.nan):>6.2f}", flush=True)
    if args.csv:
        keys = ("done", "quads", "cad_min", "cad_mean", "mean_diag", "irregular", "seconds", "h")
        write_rows(args.csv, [{"factor": f, "size": f * default, "method": name, **{k: r.get(k, "") for k in keys}}
                              for f, d, g in rows for name, r in (("dmsh", d), ("gmsh-11", g))])
    return 0


def cells(r: dict) -> str:
    if r.get("done") not in ("ok", "tris"):
        return f"{r.get('done', '-'):>6} " + " ".join("-".rjust(6) for _ in range(5))
    v = [r.get(k, np.nan) for k in ("cad_min", "cad_mean", "mean_diag", "irregular", "seconds")]
    return f"{r['quads']:>6d} " + " ".join(f"{x:>6.3f}" if k < 4 else f"{x:>6.2f}" for k, x in enumerate(v))


if __name__ == "__main__":
    sys.exit(main())
