"""Planar benchmark: dmsh-cad's methods beside Gmsh on the same fixed boundary.

    python benchmarks/planar.py [--domains DIR] [--csv out.csv]

Domains: every JSON of ``../shared/domains`` (FreeMesh-RL, MIT) that is valid as given (an odd or
self-intersecting one is reported and skipped, or, where it is a coarse polygon of corners,
resampled to 1/40 of its size), plus generated ones (L-shape, annulus, plate with holes, star).

Gmsh is given the same boundary nodes (one line per boundary edge, one segment each) and meshes
with Frontal-Delaunay for quads + Blossom recombination (``Mesh.Algorithm = 8``,
``RecombineAll``); its full-quad subdivision would split the fixed boundary, so what it gives is
quad-dominant: the table shows its quads, its leftover triangles and the scaled Jacobian of its
quads. ``Mesh.Algorithm = 11`` (quasi-structured) is tried too on the same boundary.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import dmsh_cad  # noqa: E402
from agents.geometry.loops import edge_lengths, loop_defects  # noqa: E402
from agents.geometry.quality import scaled_jacobian  # noqa: E402
from dmsh_cad.planar import METHODS  # noqa: E402


def generated() -> dict[str, tuple[np.ndarray, list[np.ndarray]]]:
    def circle(n, r=1.0, c=(0.0, 0.0)):
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return np.c_[c[0] + r * np.cos(t), c[1] + r * np.sin(t)]

    def poly(corners, h):
        out = []
        for a, b in zip(corners, corners[1:] + corners[:1]):
            a, b = np.array(a, float), np.array(b, float)
            m = max(1, int(round(np.linalg.norm(b - a) / h)))
            out.append(a + (b - a) * (np.arange(m) / m)[:, None])
        return np.concatenate(out)

    star = np.array(
        [[np.cos(t) * r, np.sin(t) * r] for t, r in zip(np.linspace(0, 2 * np.pi, 80, endpoint=False), [1.0, 0.9, 0.75, 0.6, 0.45, 0.6, 0.75, 0.9] * 10)]
    )
    return {
        "gen:l_shape": (poly([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], 0.1), []),
        "gen:annulus": (circle(64), [circle(32, 0.45)[::-1]]),
        "gen:plate_3_holes": (
            poly([(0, 0), (4, 0), (4, 2), (0, 2)], 0.125),
            [circle(20, 0.3, (0.8, 1.0)), circle(17, 0.35, (2.0, 1.0)), circle(23, 0.3, (3.2, 1.0))],
        ),
        "gen:star": (star, []),
    }


def shared_domains(folder: Path):
    out = {}
    for f in sorted(folder.glob("**/*.json")):
        outer, holes = dmsh_cad.read_domain(f)
        if loop_defects(outer):
            out[f.stem] = (outer, holes, None, "invalid: " + loop_defects(outer)[0])
            continue
        coarse = len(outer) < 24
        if coarse:
            size = float(np.ptp(outer, axis=0).max()) / 40.0
            out[f.stem] = (outer, holes, size, "resampled")
        elif len(outer) % 2:
            out[f.stem] = (outer, holes, None, "odd node count")
        else:
            out[f.stem] = (outer, holes, None, "")
    return out


def run_gmsh(points: np.ndarray, loops: list[np.ndarray], algorithm: int):
    """Gmsh on the same boundary nodes; returns (quads, triangles, sj of quads, seconds)."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("b")
        h = {}
        for lp in loops:
            le = edge_lengths(points[lp])
            for k, i in enumerate(lp):
                h[int(i)] = 0.5 * (le[k] + le[k - 1])
        tags = {int(i): gmsh.model.geo.addPoint(*points[i], 0.0, h[int(i)]) for lp in loops for i in lp}
        curve_loops = []
        for lp in loops:
            lines = [gmsh.model.geo.addLine(tags[int(a)], tags[int(b)]) for a, b in zip(lp, np.roll(lp, -1))]
            curve_loops.append(gmsh.model.geo.addCurveLoop(lines))
        gmsh.model.geo.addPlaneSurface(curve_loops)
        gmsh.model.geo.synchronize()
        for _, c in gmsh.model.getEntities(1):
            gmsh.model.mesh.setTransfiniteCurve(c, 2)
        gmsh.option.setNumber("Mesh.Algorithm", algorithm)
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)
        t = time.perf_counter()
        gmsh.model.mesh.generate(2)
        dt = time.perf_counter() - t
        node_tags, xyz, _ = gmsh.model.mesh.getNodes()
        pos = np.zeros((int(node_tags.max()) + 1, 2))
        pos[node_tags.astype(int)] = xyz.reshape(-1, 3)[:, :2]
        types, _, conn = gmsh.model.mesh.getElements(2)
        quads = np.zeros((0, 4), int)
        ntri = 0
        for ty, cn in zip(types, conn):
            if ty == 3:
                quads = cn.reshape(-1, 4).astype(int)
            elif ty == 2:
                ntri = len(cn) // 3
        sj = scaled_jacobian(pos, quads) if len(quads) else np.zeros(0)
        if len(sj) and np.mean(sj) < 0:  # gmsh wound them clockwise
            sj = scaled_jacobian(pos, quads[:, ::-1])
        return len(quads), ntri, sj, dt
    except Exception as exc:  # gmsh raises bare Exceptions
        return 0, 0, np.zeros(0), float("nan"), str(exc)[:40]
    finally:
        gmsh.finalize()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domains", default=str(ROOT.parent / "shared" / "domains"))
    ap.add_argument("--csv", default=None)
    ap.add_argument("--no-gmsh", action="store_true")
    args = ap.parse_args(argv)
    cases = {}
    folder = Path(args.domains)
    if folder.is_dir():
        cases.update(shared_domains(folder))
    for k, (o, hs) in generated().items():
        cases[k] = (o, hs, None, "")
    methods = [m for m in ("agent", "expert", "fallback") if m in METHODS]
    rows = []
    head = f"{'domain':24s} {'nodes':>5s} {'method':10s} {'done':>4s} {'quads':>6s} {'tris':>5s} {'minSJ':>6s} {'meanSJ':>6s} {'<0.3%':>6s} {'time s':>7s}  note"
    print(head)
    print("-" * len(head))
    for name, (outer, holes, size, note) in cases.items():
        if note.startswith("invalid") or note == "odd node count":
            print(f"{name:24s} {len(outer):5d} {'-':10s} {'skip':>4s}  {note}")
            rows.append({"domain": name, "nodes": len(outer), "method": "-", "note": note})
            continue
        pts, loops = dmsh_cad.planar.prepare_region(outer, holes, size)
        for m in methods:
            t = time.perf_counter()
            try:
                mesh = dmsh_cad.mesh_polygon(outer, holes, size=size, method=m)
                dt = time.perf_counter() - t
                q = mesh.quality()
                row = dict(domain=name, nodes=len(pts), method=m, done=1, quads=q["quads"], tris=0, min=q["min"], mean=q["mean"], below=100 * q["below_0.3"], seconds=dt, note=note)
            except dmsh_cad.DmshError as exc:
                row = dict(domain=name, nodes=len(pts), method=m, done=0, quads=0, tris=0, min=np.nan, mean=np.nan, below=np.nan, seconds=time.perf_counter() - t, note=str(exc)[:50])
            rows.append(row)
        if not args.no_gmsh:
            for alg, label in ((8, "gmsh-8+bl"), (11, "gmsh-11")):
                res = run_gmsh(pts, loops, alg)
                nq, nt, sj, dt = res[:4]
                gnote = res[4] if len(res) > 4 else ("quad-dominant" if nt else "")
                rows.append(dict(domain=name, nodes=len(pts), method=label, done=int(nq > 0 and nt == 0), quads=nq, tris=nt, min=float(sj.min()) if len(sj) else np.nan, mean=float(sj.mean()) if len(sj) else np.nan, below=100 * float(np.mean(sj < 0.3)) if len(sj) else np.nan, seconds=dt, note=gnote))
        for r in rows:
            if r["domain"] == name and "done" in r:
                print(f"{r['domain']:24s} {r['nodes']:5d} {r['method']:10s} {r['done']:4d} {r['quads']:6d} {r['tris']:5d} {r['min']:6.3f} {r['mean']:6.3f} {r['below']:6.1f} {r['seconds']:7.3f}  {r['note']}")
    done = [r for r in rows if r.get("method") == "fallback"]
    if done:
        ok = [r for r in done if r["done"]]
        print(
            f"\nfallback: finished {len(ok)}/{len(done)}; global min {min(r['min'] for r in ok):.3f}; "
            f"mean of means {np.mean([r['mean'] for r in ok]):.3f}; total {sum(r['seconds'] for r in done):.2f}s"
        )
    if args.csv:
        keys = ["domain", "nodes", "method", "done", "quads", "tris", "min", "mean", "below", "seconds", "note"]
        with open(args.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, keys)
            w.writeheader()
            for r in rows:
                w.writerow({k: r.get(k, "") for k in keys})
    return 0


if __name__ == "__main__":
    sys.exit(main())
