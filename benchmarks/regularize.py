"""Cavity remeshing (``dmsh_cad.regularize``) on the fallback's meshes of the FreeMesh-RL domains.

    python benchmarks/regularize.py [--rings N] [--pairs D] [--pair-rings R] [--star-below Q]
                                    [--domains DIR] [--csv out.csv]

Every domain of ``../shared/domains/freemesh-rl`` (boundary node lists, MIT) is meshed by the
fallback (``dmsh_cad.fallback.mesh_region``, its defaults), then remeshed in cavities; the table
gives per domain the quads, the irregular nodes (interior nodes with other than four quads,
boundary nodes with other than the ideal of their angle: ``regularize.irregular_nodes``), the
minimum and mean scaled Jacobian before and after, and the two times. The options change the
pass's parameters for an ablation (``--pairs 0``: no paired cavities; ``--star-below 0``: the
star patches never fully smoothed). One process, one core.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from bench_csv import write_rows

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    from agents.geometry.quality import scaled_jacobian
    from agents.mesher.domains import load_domain
    from dmsh_cad import regularize as reg
    from dmsh_cad.fallback import mesh_region
    from dmsh_cad.planar import prepare_region

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domains", default=str(ROOT.parent / "shared" / "domains" / "freemesh-rl"))
    ap.add_argument("--rings", type=int, default=reg.RINGS)
    ap.add_argument("--pairs", type=int, default=reg.PAIR_DEPTH)
    ap.add_argument("--pair-rings", type=int, default=reg.PAIR_RINGS)
    ap.add_argument("--star-below", type=float, default=reg.STAR_OPTIMIZE_BELOW)
    ap.add_argument("--csv", default=None)
    args = ap.parse_args(argv)
    reg.PAIR_RINGS = args.pair_rings
    reg.STAR_OPTIMIZE_BELOW = args.star_below
    paths = sorted(Path(args.domains).glob("*.json"))
    if not paths:
        print(f"no domains in {args.domains}")
        return 1
    print(f"rings {args.rings}, pairs {args.pairs} (rings {args.pair_rings}), star smoothing below {args.star_below}")
    head = f"{'domain':20s} {'quads':>11s} {'irregular':>9s} {'min':>13s} {'mean':>15s} {'fallback s':>10s} {'pass s':>7s}"
    print(head)
    print("-" * len(head))
    rows = []
    for path in paths:
        loop = load_domain(path)
        if loop is None:
            continue
        pts, loops = prepare_region(loop)
        t = time.perf_counter()
        P, Q = mesh_region(pts, loops)
        t_fb = time.perf_counter() - t
        t = time.perf_counter()
        P2, Q2, _ = reg.regularize(P, Q, loops, rings=args.rings, pairs=args.pairs)
        t_reg = time.perf_counter() - t
        a, b = scaled_jacobian(P, Q), scaled_jacobian(P2, Q2)
        row = dict(
            domain=path.stem, quads=len(Q), quads_after=len(Q2),
            irregular=len(reg.irregular_nodes(P, Q, loops)), irregular_after=len(reg.irregular_nodes(P2, Q2, loops)),
            min=float(a.min()), min_after=float(b.min()), mean=float(a.mean()), mean_after=float(b.mean()),
            fallback_seconds=t_fb, pass_seconds=t_reg,
        )
        rows.append(row)
        print(
            f"{row['domain'][:20]:20s} {row['quads']:5d}->{row['quads_after']:5d} {row['irregular']:4d}->{row['irregular_after']:4d}"
            f" {row['min']:.3f}->{row['min_after']:.3f} {row['mean']:.4f}->{row['mean_after']:.4f}"
            f" {t_fb:10.2f} {t_reg:7.2f}",
            flush=True,
        )
    tot = {k: sum(r[k] for r in rows) for k in ("irregular", "irregular_after", "fallback_seconds", "pass_seconds")}
    print(
        f"\n{len(rows)} domains: irregular nodes {tot['irregular']} -> {tot['irregular_after']}"
        f" ({1 - tot['irregular_after'] / max(tot['irregular'], 1):.1%} fewer); mean of means"
        f" {np.mean([r['mean'] for r in rows]):.4f} -> {np.mean([r['mean_after'] for r in rows]):.4f};"
        f" minimum lower on {sum(r['min_after'] < r['min'] - 1e-12 for r in rows)};"
        f" time {tot['fallback_seconds']:.1f} s fallback, {tot['pass_seconds']:.1f} s pass"
    )
    if args.csv:
        write_rows(args.csv, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
