"""Curriculum and warm-start ablation of the meshing agent, on the held-out FreeMesh-RL domains.

    python benchmarks/mesher_ablation.py [--steps 30000] [--seeds 1 2 3] [--out runs/ablation]

Three variants, the same number of environment steps each, several seeds:

* ``baseline``   -- no phase 1 (ensemble training from the start), no warm start;
* ``curriculum`` -- phase 1 on the unit square for a third of the steps, then ensemble training;
* ``curriculum+bc`` -- the same, warm-started by behaviour cloning on expert demonstrations.

Each run is ``python -m agents.train mesher ...`` (one thread); each result is evaluated by
:func:`agents.evaluate.evaluate_mesher` (agent alone, no fallback). The table gives, per variant,
the completion rate and the paper's columns (mean, variance, global minimum of the scaled
Jacobian over all quads of the finished held-out domains) averaged over seeds, with the spread.
Rows go to ``OUT/ablation.csv``. Runs already finished in ``OUT`` are reused.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.evaluate import evaluate_mesher, summarize  # noqa: E402


def variants(steps: int) -> dict[str, list[str]]:
    p1 = str(steps // 3)
    return {
        "baseline": ["--phase1-steps", "0"],
        "curriculum": ["--phase1-steps", p1],
        "curriculum+bc": ["--phase1-steps", p1, "--bc-demo-steps", "3000", "--bc-steps", "1000"],
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=30_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--out", default="runs/ablation")
    ap.add_argument("--only", nargs="*", default=None, help="variants to run (default all)")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, extra in variants(a.steps).items():
        if a.only and name not in a.only:
            continue
        for seed in a.seeds:
            run = out / f"{name}-s{seed}"
            if not (run / "mesher.pt").exists():
                cmd = [sys.executable, "-m", "agents.train", "mesher", "--run-dir", str(run), "--seed", str(seed),
                       "--total-steps", str(a.steps), "--eval-every", str(10**9), "--threads", "1", *extra]
                print(" ".join(cmd), flush=True)
                with open(out / f"{name}-s{seed}.log", "w") as log:
                    subprocess.run(cmd, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, check=True)
            ev = evaluate_mesher(weights=run / "mesher.pt", expert=False)
            s = summarize(ev["agent"])
            rows.append({"variant": name, "seed": seed, **s})
            print(f"{name:<14} seed {seed}: completion {s['completion']:.3f} mean {s['mean']:.4f} "
                  f"variance {s['variance']:.5f} global_min {s['global_min']:.4f}", flush=True)
    with open(out / "ablation.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"\n{'variant':<14} {'seeds':>5} {'completion':>12} {'mean':>16} {'variance':>18} {'global min':>16}")
    for name in dict.fromkeys(r["variant"] for r in rows):
        rs = [r for r in rows if r["variant"] == name]

        def ms(key, rs=rs):
            v = np.array([r[key] for r in rs], dtype=float)
            return f"{np.nanmean(v):.4f} ± {np.nanstd(v):.4f}"

        print(f"{name:<14} {len(rs):>5} {ms('completion'):>12} {ms('mean'):>16} {ms('variance'):>18} {ms('global_min'):>16}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
