"""Evaluate a trained agent.  ``python -m agents.evaluate mesher [--domains DIR] [--weights W]``
(the hole agent: ``python -m agents.evaluate hole [--options]``, :mod:`agents.hole.evaluate`; block
decomposition: ``python -m agents.evaluate block``, :mod:`agents.block.evaluate`)

For the meshing agent: every held-out FreeMesh-RL domain (:data:`agents.mesher.domains.HELD_OUT`;
``--all`` takes every domain of ``DIR``), meshed by the agent alone (no fallback: deterministic
policy, then up to ``--retries`` sampled episodes) and by the rule-based expert beside it, both
followed by the same smoothing as in ``mesh_polygon``. Per domain: finished, attempts, quads,
min / mean / variance of the scaled Jacobian, steps, seconds. The summary gives the completion
rate and, over all quads of the finished domains, the mean, the variance and the global minimum
(the paper's table), and the same over the domains both methods finished.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np


def _agent(loop: np.ndarray, policy, retries: int):
    from agents.mesher.policy import mesh_loops
    from dmsh_cad.planar import smooth_env_mesh

    t = time.perf_counter()
    ((P, Q, res),) = mesh_loops([loop], policy, retries=retries)
    row = {"finished": bool(res["finished"]), "attempts": res["attempts"], "steps": res["steps"]}
    if res["finished"]:
        xy, quads = smooth_env_mesh(loop, np.arange(len(loop)), P, Q, "agent")
        row["sj"] = _sj(xy, quads)
    row["seconds"] = time.perf_counter() - t
    return row


def _expert(loop: np.ndarray):
    from agents.envs.mesh_env import MeshEnv
    from agents.mesher.expert import solve
    from dmsh_cad.planar import smooth_env_mesh

    t = time.perf_counter()
    env = MeshEnv()
    finished, steps, _ = solve(env, {"loops": [loop]})
    row = {"finished": bool(finished), "attempts": 1, "steps": steps}
    if finished:
        P, Q = env.mesh()
        xy, quads = smooth_env_mesh(loop, np.arange(len(loop)), P, Q, "expert")
        row["sj"] = _sj(xy, quads)
    row["seconds"] = time.perf_counter() - t
    return row


def _sj(xy, quads) -> np.ndarray:
    from agents.geometry.quality import scaled_jacobian

    return scaled_jacobian(xy, quads)


def summarize(rows: list[dict], names=None) -> dict:
    rows = [r for r in rows if names is None or r["domain"] in names]
    done = [r for r in rows if r["finished"]]
    allq = np.concatenate([r["sj"] for r in done]) if done else np.zeros(0)
    return {
        "domains": len(rows),
        "finished": len(done),
        "completion": len(done) / max(len(rows), 1),
        "mean": float(allq.mean()) if len(allq) else float("nan"),
        "variance": float(allq.var()) if len(allq) else float("nan"),
        "global_min": float(allq.min()) if len(allq) else float("nan"),
        "mean_of_domain_means": float(np.mean([r["sj"].mean() for r in done])) if done else float("nan"),
        "seconds": float(sum(r["seconds"] for r in rows)),
    }


def validation_domains(n: int, seed: int = 2027) -> dict:
    """``n`` generated domains (the training distribution, other draws): for choosing among
    checkpoints without looking at the held-out domains."""
    from agents.mesher.domains import generated_domain

    rng = np.random.default_rng(seed)
    return {f"gen{i:03d}": generated_domain(rng) for i in range(n)}


def evaluate_mesher(domains_dir=None, weights=None, all_domains=False, retries=2, expert=True, generated=0):
    from agents.mesher.domains import HELD_OUT, shared_domains
    from agents.mesher.policy import WEIGHTS, MesherPolicy

    policy = MesherPolicy.load(weights or WEIGHTS)
    if generated:
        loops = validation_domains(generated)
    else:
        loops = shared_domains(None if all_domains else HELD_OUT, domains_dir)
    if not loops:
        raise SystemExit(f"no domains found in {domains_dir}")
    rows = {"agent": [], "expert": []}
    for name, loop in loops.items():
        a = _agent(loop, policy, retries)
        a.update(domain=name, nodes=len(loop))
        rows["agent"].append(a)
        if expert:
            e = _expert(loop)
            e.update(domain=name, nodes=len(loop))
            rows["expert"].append(e)
    return rows


def _fmt(r):
    if not r["finished"]:
        return f"{'no':>4} {'':>6} {'':>6} {'':>6} {'':>8} {r['steps']:>6} {r['seconds']:>6.1f}"
    sj = r["sj"]
    return (f"{'yes':>4} {len(sj):>6} {sj.min():>6.3f} {sj.mean():>6.3f} {sj.var():>8.5f} "
            f"{r['steps']:>6} {r['seconds']:>6.1f}")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "hole":
        from agents.hole.evaluate import main as main_hole

        return main_hole(argv[1:])
    if argv and argv[0] == "block":
        from agents.block.evaluate import main as main_block

        return main_block(argv[1:])
    if not argv or argv[0] != "mesher":
        print("usage: python -m agents.evaluate mesher|hole|block [--options]", file=sys.stderr)
        return 2
    p = argparse.ArgumentParser(prog="python -m agents.evaluate mesher")
    p.add_argument("--domains", default=None, help="folder of JSON domains (default ../shared/domains)")
    p.add_argument("--weights", default=None, help="actor file (default agents/weights/mesher.pt)")
    p.add_argument("--all", action="store_true", help="every domain of the folder, not only the held-out ones")
    p.add_argument("--retries", type=int, default=2, help="sampled episodes after a failed deterministic one")
    p.add_argument("--no-expert", action="store_true", help="skip the expert's column")
    p.add_argument("--generated", type=int, default=0,
                   help="evaluate on this many generated validation domains instead (checkpoint choice)")
    p.add_argument("--csv", default=None, help="per-domain rows to this CSV")
    p.add_argument("--json", default=None, help="summary to this JSON")
    a = p.parse_args(argv[1:])
    rows = evaluate_mesher(a.domains, a.weights, a.all, a.retries, not a.no_expert, a.generated)
    head = f"{'done':>4} {'quads':>6} {'min':>6} {'mean':>6} {'var':>8} {'steps':>6} {'s':>6}"
    print(f"{'domain':<20} {'nodes':>5} | agent: {head}" + (f" | expert: {head}" if rows["expert"] else ""))
    for i, r in enumerate(rows["agent"]):
        line = f"{r['domain']:<20} {r['nodes']:>5} |        {_fmt(r)}"
        if rows["expert"]:
            line += f" |         {_fmt(rows['expert'][i])}"
        print(line)
    summary = {"agent": summarize(rows["agent"])}
    if rows["expert"]:
        summary["expert"] = summarize(rows["expert"])
        both = {r["domain"] for r, e in zip(rows["agent"], rows["expert"]) if r["finished"] and e["finished"]}
        summary["agent_on_common"] = summarize(rows["agent"], both)
        summary["expert_on_common"] = summarize(rows["expert"], both)
    for k, s in summary.items():
        print(f"{k:<17} " + "  ".join(f"{key} {v:.4f}" if isinstance(v, float) else f"{key} {v}" for key, v in s.items()))
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["domain", "nodes", "method", "finished", "attempts", "quads", "min", "mean", "variance", "steps", "seconds"])
            for method, rs in rows.items():
                for r in rs:
                    sj = r.get("sj")
                    w.writerow([r["domain"], r["nodes"], method, int(r["finished"]), r["attempts"],
                                len(sj) if sj is not None else 0,
                                *(f"{v:.5f}" for v in ((sj.min(), sj.mean(), sj.var()) if sj is not None else (np.nan,) * 3)),
                                r["steps"], f"{r['seconds']:.2f}"])
    if a.json:
        Path(a.json).write_text(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
