"""Evaluate block decomposition.  ``python -m agents.evaluate block [--weights W] [--domains N]``

The paper's table 2 on two held-out sets: ``--domains`` generated concave domains of the seed
training never draws (:data:`agents.block.train.HELD_OUT_SEED`), and the FreeMesh-RL domains the
meshing agent was not trained on (:data:`agents.mesher.domains.HELD_OUT`; the block agent trains
on generated domains only). Per domain and decomposition (the block agent, deterministic, played
in :class:`agents.envs.block_env.BlockEnv` with ``--weights``; the geometric splitter,
``dmsh_cad.decompose.decompose(holes=False)``; none), the blocks are sampled with parity by the
decomposition stage (:func:`dmsh_cad.planar_layout.sampled_blocks`) and meshed twice:

* by the meshing agent alone (``method="agent"``, no fallback, blocks of a domain in one
  batch): whether it finishes every block (the completion rate), and the mesh where it does;
* by the pipeline's registry (``"auto"``: mapped, submap, agent, fallback), stitched by node id.

Table, per set, decomposition and mesher: ``n``, ``blocks`` per domain, ``done`` (the share of
domains meshed), ``time`` (mean seconds of meshing per domain), ``sj_mean`` and ``sj_var``
(over all quads of the meshed domains), ``sj_min`` (the least), ``irregular`` (mean share of
interior nodes of valence other than 4), and on the last columns the same mean and irregular
share over the domains every decomposition finished (``both_mean``, ``both_irr``: a fair
comparison). A failure is reported on its row, not raised.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

MESHERS = {"agent": ("agent",), "auto": None}  # None: dmsh_cad.surface.method_order("auto")


def decomposition(domain, method: str, policy=None):
    """``(blocks, cuts)`` of ``domain`` by ``method``: ``"agent"`` (``policy`` played in the
    environment, deterministic), ``"geometric"`` or ``"none"``."""
    from dmsh_cad.decompose import decompose

    if method == "none":
        return [tuple(domain.loops)], []
    if method == "geometric":
        d = decompose(domain.points, list(domain.loops), domain.size, holes=False)
        return list(d.blocks), list(d.cuts)
    from agents.envs.block_env import BlockEnv

    env = BlockEnv(image_size=policy.actor.config.image_size)
    obs, info = env.reset(options={"domain": domain})
    done = env.target is None
    while not done:
        obs, _r, term, trunc, info = env.step(policy.act(obs))
        done = term or trunc
    return list(env.blocks), list(env.cuts)


def mesh_row(domain, blocks, cuts, order) -> dict:
    """The final mesh of a decomposition by the methods ``order``: its figures (see the module)."""
    from agents.geometry.quality import irregular_share, scaled_jacobian
    from dmsh_cad.planar import run_methods
    from dmsh_cad.planar_layout import mesh_sampled, region_cuts, sampled_blocks

    P, loops = domain.points, list(domain.loops)
    t = time.perf_counter()
    try:
        if not cuts:
            xy, quads, _ = run_methods(P, loops, order)
        else:
            rc = region_cuts(P, cuts, blocks, ["split"] * len(blocks))
            xy, regions, types, ids = sampled_blocks(P, loops, rc, domain.size)
            xy, quads, _ = mesh_sampled(xy, regions, types, ids, rc.made, order)
        from dmsh_cad.mesh import QuadMesh

        QuadMesh(xy, quads).validate()
    except Exception as exc:  # reported on the row
        return {"meshed": False, "error": f"{type(exc).__name__}: {exc}", "seconds": time.perf_counter() - t}
    sj = scaled_jacobian(xy, quads)
    return {"meshed": True, "sj": sj, "irregular": irregular_share(quads), "seconds": time.perf_counter() - t}


def evaluate_block(sets: dict, weights=None, progress=None) -> dict:
    """set -> decomposition -> mesher -> per-domain rows (decompositions: agent when
    ``weights``, geometric, none)."""
    from dmsh_cad.surface import method_order

    policy = None
    if weights is not None:
        from agents.block.networks import BlockPolicy

        policy = BlockPolicy.load(weights)
    methods = (["agent"] if policy is not None else []) + ["geometric", "none"]
    orders = {k: (v if v is not None else method_order("auto")) for k, v in MESHERS.items()}
    out: dict = {}
    for name, domains in sets.items():
        out[name] = {m: {k: [] for k in orders} for m in methods}
        for d in domains:
            for m in methods:
                t = time.perf_counter()
                blocks, cuts = decomposition(d, m, policy)
                dt = time.perf_counter() - t
                for k, order in orders.items():
                    row = dict(mesh_row(d, blocks, cuts, order), domain=d.name, blocks=len(blocks), decompose_seconds=dt)
                    out[name][m][k].append(row)
                    if progress:
                        progress(name, m, k, row)
    return out


def summarize(rows: list[dict], both: set[int]) -> dict:
    done = [r for r in rows if r["meshed"]]
    sj = np.concatenate([r["sj"] for r in done]) if done else np.zeros(0)
    fair = [r for i, r in enumerate(rows) if i in both]
    fair_sj = np.concatenate([r["sj"] for r in fair]) if fair else np.zeros(0)
    nan = float("nan")
    return {
        "n": len(rows), "blocks": float(np.mean([r["blocks"] for r in rows])) if rows else nan,
        "done": len(done) / max(len(rows), 1),
        "time": float(np.mean([r["seconds"] for r in rows])) if rows else nan,
        "sj_mean": float(sj.mean()) if len(sj) else nan, "sj_var": float(sj.var()) if len(sj) else nan,
        "sj_min": float(sj.min()) if len(sj) else nan,
        "irregular": float(np.mean([r["irregular"] for r in done])) if done else nan,
        "both_n": len(fair), "both_mean": float(fair_sj.mean()) if len(fair_sj) else nan,
        "both_irr": float(np.mean([r["irregular"] for r in fair])) if fair else nan,
    }


HEAD = (f"{'set':<10} {'decompose':<10} {'mesher':<6} {'n':>4} {'blocks':>6} {'done':>6} {'time':>7} "
        f"{'sj_mean':>7} {'sj_var':>7} {'sj_min':>7} {'irreg':>6} {'both':>4} {'b_mean':>7} {'b_irr':>6}")


def table(rows: dict) -> tuple[list[str], dict]:
    lines, summary = [HEAD], {}
    for name, by_method in rows.items():
        summary[name] = {}
        meshers = next(iter(by_method.values())).keys()
        for k in meshers:
            n = len(next(iter(by_method.values()))[k])
            both = {i for i in range(n) if all(by_method[m][k][i]["meshed"] for m in by_method)}
            for m in by_method:
                s = summarize(by_method[m][k], both)
                summary[name].setdefault(m, {})[k] = s
                lines.append(f"{name:<10} {m:<10} {k:<6} {s['n']:>4} {s['blocks']:>6.2f} {s['done']:>6.3f} {s['time']:>7.3f} "
                             f"{s['sj_mean']:>7.4f} {s['sj_var']:>7.4f} {s['sj_min']:>7.4f} {s['irregular']:>6.4f} "
                             f"{s['both_n']:>4} {s['both_mean']:>7.4f} {s['both_irr']:>6.4f}")
    return lines, summary


def freemesh_domains():
    """The meshing agent's held-out FreeMesh-RL domains as block-env domains (h: the median
    boundary spacing)."""
    from agents.hole.domains import HoledDomain
    from agents.mesher.domains import HELD_OUT, shared_domains

    out = []
    for name, loop in shared_domains(HELD_OUT).items():
        h = float(np.median(np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1)))
        out.append(HoledDomain(loop, (np.arange(len(loop)),), h, f"freemesh:{name}"))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.evaluate block", description=__doc__.split("\n")[0])
    p.add_argument("--weights", default=None, help="the block agent's actor (default: no agent row)")
    p.add_argument("--domains", type=int, default=40, help="generated held-out domains")
    p.add_argument("--seed", type=int, default=None, help="their seed (default agents.block.train.HELD_OUT_SEED)")
    p.add_argument("--no-freemesh", action="store_true", help="the generated set only")
    p.add_argument("--json", default=None, help="the summary to this JSON")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    from agents.block.domains import concave_domains
    from agents.block.train import HELD_OUT_SEED

    if a.weights is not None and not Path(a.weights).exists():
        print(f"error: no such weights file: {a.weights}", file=sys.stderr)
        return 2
    seed = HELD_OUT_SEED if a.seed is None else a.seed
    sets = {"generated": concave_domains(seed, a.domains)}
    if not a.no_freemesh:
        sets["freemesh"] = freemesh_domains()

    def tick(name, m, k, row):
        if not a.quiet:
            what = row.get("error", "") or f"sj {row['sj'].mean():.3f}/{row['sj'].min():.3f} irr {row['irregular']:.3f}"
            print(f"  {name:<10} {m:<10} {k:<6} {row['domain'][:30]:<30} blocks {row['blocks']:>3} {what[:80]}", flush=True)

    rows = evaluate_block(sets, a.weights, tick)
    lines, summary = table(rows)
    print("\n".join(lines))
    if a.json:
        Path(a.json).write_text(json.dumps({"weights": a.weights, "seed": seed, "sets": summary}, indent=2, default=float))
    return 0
