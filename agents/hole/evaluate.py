"""Evaluate the hole agent.  ``python -m agents.evaluate hole [--weights W] [--samples K] ...``

Two held-out sets: ``--domains`` generated domains of the seed training never draws
(:data:`agents.hole.train.HELD_OUT_SEED`), and the holed faces of the parts in
``../shared/step-corpus`` in their planar frames (dumped once by
:func:`agents.dump_blocks.dump_blocks` and cached, ``--cache``). Per domain and method:

* the decomposition: the hole stage of :func:`dmsh_cad.decompose.decompose` (``reflex=False``,
  as :class:`agents.envs.hole_env.HoleEnv` plays it) with the agent's chooser
  (:class:`agents.hole.chooser.AgentHoleChooser`: deterministic, then with ``--samples K``
  candidates; a hole no action of the agent cuts falls back to the geometric chooser, counted),
  the geometric chooser, or no decomposition;
* its final mesh: the blocks sampled with parity by the decomposition stage
  (:func:`dmsh_cad.planar_layout.sampled_blocks`, what ``HoleEnv.final_blocks`` gives), meshed
  by the 2D pipeline's method registry and smoothing and stitched by node id
  (:func:`dmsh_cad.planar_layout.mesh_sampled`), validated (all-quad, no inverted quad); "none"
  is the domain meshed whole the same way, its nodes kept (``decompose="none"``).

The table, per set and method: ``success`` (share of domains with every hole cut: all blocks
simply connected), ``blocks`` per domain, ``min_angle`` (the least angle, in degrees, that any
cut leaves with the boundary at its ends, over the set), ``convexity`` (mean over domains of
the mean block area over the convex hull area of its outer loop; a block's holes count against
its area), ``meshed`` (share of domains with a valid final mesh), and over the meshed domains
the final mesh's scaled Jacobian ``sj_mean`` (mean of the meshes' means) and ``sj_min`` (the
least), and ``irregular`` (mean share of interior nodes of valence other than 4: DESIGN.md's
measures, :meth:`dmsh_cad.mesh.QuadMesh.quality`); ``agent``/``fallback``: the holes the agent
cut and those the geometric chooser cut in its place; ``s/hole``: the agent chooser's time per
hole. A domain that fails is reported on its row (``error``), not raised.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np
import shapely

ROOT = Path(__file__).resolve().parents[2]
CORPUS = ROOT.parent / "shared" / "step-corpus"
CACHE = Path("runs/hole-eval/corpus.npz")
STEP_SUFFIXES = (".step", ".stp")
DEGREES = 180.0 / np.pi


def held_out_seed() -> int:
    """:data:`agents.hole.train.HELD_OUT_SEED` (2024 where that module cannot be imported)."""
    try:
        from agents.hole.train import HELD_OUT_SEED
    except Exception:  # the training script may be mid-edit; its seed is 2024
        return 2024
    return int(HELD_OUT_SEED)


def corpus_domains(cache: Path = CACHE, corpus: Path = CORPUS) -> tuple[list, dict[str, str]]:
    """The holed faces of every STEP part in ``corpus`` as domains, from ``cache`` when it
    exists, else dumped (:func:`agents.dump_blocks.dump_blocks`, ``holed_only``) and cached.

    Returns:
        ``(domains, failed)``: the domains, and model -> why it could not be dumped.
    """
    from agents.hole.domains import load_domains, load_meta, save_domains

    cache = Path(cache)
    if cache.exists():
        meta = load_meta(cache)
        failed = json.loads(meta.get("failed", "{}"))
        return load_domains(cache), failed
    from agents.dump_blocks import dump_blocks

    domains, failed = [], {}
    for path in sorted(p for p in Path(corpus).iterdir() if p.suffix.lower() in STEP_SUFFIXES):
        try:
            got, _left_out, _size = dump_blocks(path, holed_only=True)
        except Exception as exc:  # a model the pipeline cannot take: reported, not fatal
            failed[path.name] = f"{type(exc).__name__}: {exc}"
            continue
        domains.extend(d for d in got if d.n_holes)
    cache.parent.mkdir(parents=True, exist_ok=True)
    save_domains(cache, domains, source=str(corpus), failed=json.dumps(failed))
    return domains, failed


def block_convexity(points: np.ndarray, block) -> float:
    """A block's area (its holes subtracted) over the area of its outer loop's convex hull."""
    poly = shapely.Polygon(points[np.asarray(block[0])], [points[np.asarray(h)] for h in block[1:]])
    return float(poly.area / max(poly.exterior.convex_hull.area, 1e-300))


def cut_angles(points: np.ndarray, blocks, cuts) -> np.ndarray:
    """The angles (radians) the cuts leave with the boundary at their ends: each block's
    interior angle at every node of it that ends a cut (one side of the cut at that node)."""
    from agents.geometry.loops import interior_angles

    ends = np.array([n for c in cuts for n in c], dtype=np.int64)
    out = []
    for blk in blocks:
        for lp in blk:
            lp = np.asarray(lp)
            at = np.isin(lp, ends)
            if at.any():
                out.append(interior_angles(points[lp])[at])
    return np.concatenate(out) if out else np.zeros(0)


def _mesh_row(mesh) -> dict:
    q = mesh.quality()
    return {"meshed": True, "quads": int(q["quads"]), "sj_min": float(q["min"]), "sj_mean": float(q["mean"]), "irregular": float(q["irregular"])}


def evaluate_domain(domain, method: str, order, chooser=None) -> dict:
    """One domain by one method (``"agent"`` with ``chooser``, ``"geometric"``, ``"none"``):
    its row (see the module); a failure is the row's ``error``."""
    from dmsh_cad.decompose import decompose
    from dmsh_cad.mesh import QuadMesh
    from dmsh_cad.planar import run_methods
    from dmsh_cad.planar_layout import mesh_sampled, region_cuts, sampled_blocks

    P, loops = domain.points, list(domain.loops)
    row = {"domain": domain.name, "holes": domain.n_holes, "nodes": domain.n_nodes, "meshed": False}
    t = time.perf_counter()
    try:
        if method == "none":
            blocks, cuts = [tuple(loops)], []
        else:
            d = decompose(P, loops, domain.size, reflex=False, hole_chooser=chooser)
            blocks, cuts = list(d.blocks), list(d.cuts)
        row["blocks"] = len(blocks)
        row["success"] = all(len(b) == 1 for b in blocks)
        ang = cut_angles(P, blocks, cuts)
        row["min_angle"] = float(ang.min() * DEGREES) if len(ang) else float("nan")
        row["convexity"] = float(np.mean([block_convexity(P, b) for b in blocks]))
        if chooser is not None:
            info = chooser.info()
            row.update(agent=info["holes_by_agent"], fallback=info["fallbacks"], agent_seconds=info["seconds"], decisions=info["decisions"])
        row["seconds_decompose"] = time.perf_counter() - t
        if method == "none" or not cuts:
            xy, quads, _info = run_methods(P, loops, order)
        else:
            rc = region_cuts(P, d.cuts, d.blocks, d.kinds)
            xy, regions, types, ids = sampled_blocks(P, loops, rc, domain.size)
            xy, quads, _infos = mesh_sampled(xy, regions, types, ids, rc.made, order)
        row.update(_mesh_row(QuadMesh(xy, quads).validate()))
    except Exception as exc:  # reported per domain: the evaluation goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
    row["seconds"] = time.perf_counter() - t
    return row


def method_names(samples: int) -> list[str]:
    """The methods of the table: the agent deterministic, with ``samples`` candidates (when
    more than 0), the geometric chooser, no decomposition."""
    return ["agent"] + ([f"agent+{samples}"] if samples else []) + ["geometric", "none"]


def evaluate_hole(sets: dict[str, list], weights=None, samples: int = 0, progress=None) -> dict:
    """Every domain of every set by every method of :func:`method_names`.

    Args:
        sets: set name -> its domains.
        weights: the agent's weights (default: :func:`agents.hole.chooser.weights_path`).
        samples: K for the sampling method (0: none).
        progress: called as ``progress(set, method, row)`` after each domain.

    Returns:
        set -> method -> per-domain rows.
    """
    from agents.hole.chooser import load_chooser
    from dmsh_cad.surface import method_order

    load_chooser(weights)  # missing weights: refused before any work
    order = method_order("auto")
    out: dict[str, dict[str, list]] = {}
    for name, domains in sets.items():
        out[name] = {m: [] for m in method_names(samples)}
        for domain in domains:
            for m in out[name]:
                chooser = None
                if m.startswith("agent"):
                    chooser = load_chooser(weights, samples=samples if m != "agent" else 0)
                row = evaluate_domain(domain, "agent" if chooser is not None else m, order, chooser)
                out[name][m].append(row)
                if progress:
                    progress(name, m, row)
    return out


def _mean(xs) -> float:
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def summarize(rows: list[dict]) -> dict:
    """The table's row of one set and method (see the module)."""
    done = [r for r in rows if "error" not in r or "blocks" in r]
    meshed = [r for r in rows if r["meshed"]]
    angles = [r["min_angle"] for r in done if np.isfinite(r.get("min_angle", np.nan))]
    n = max(len(rows), 1)
    out = {
        "domains": len(rows),
        "success": sum(bool(r.get("success")) for r in rows) / n,
        "blocks": _mean(r.get("blocks") for r in done),
        "min_angle": float(min(angles)) if angles else float("nan"),
        "convexity": _mean(r.get("convexity") for r in done),
        "meshed": len(meshed) / n,
        "sj_mean": _mean(r["sj_mean"] for r in meshed),
        "sj_min": float(min(r["sj_min"] for r in meshed)) if meshed else float("nan"),
        "irregular": _mean(r["irregular"] for r in meshed),
        "failed": sum("error" in r for r in rows),
        "seconds": float(sum(r["seconds"] for r in rows)),
    }
    if any("agent" in r for r in rows):
        holes = sum(r.get("decisions", 0) for r in rows)
        out.update(
            agent=int(sum(r.get("agent", 0) for r in rows)),
            fallback=int(sum(r.get("fallback", 0) for r in rows)),
            seconds_per_hole=float(sum(r.get("agent_seconds", 0.0) for r in rows) / max(holes, 1)),
        )
    return out


HEAD = (f"{'set':<10} {'method':<10} {'n':>4} {'success':>7} {'blocks':>6} {'min_ang':>7} {'convex':>6} "
        f"{'meshed':>6} {'sj_mean':>7} {'sj_min':>7} {'irreg':>6} {'agent':>5} {'fallbk':>6} {'s/hole':>7} {'s':>7}")


def format_row(name: str, method: str, s: dict) -> str:
    """One line of the table."""
    agent = (f"{s['agent']:>5} {s['fallback']:>6} {s['seconds_per_hole']:>7.4f}" if "agent" in s
             else f"{'':>5} {'':>6} {'':>7}")
    return (f"{name:<10} {method:<10} {s['domains']:>4} {s['success']:>7.3f} {s['blocks']:>6.2f} "
            f"{s['min_angle']:>7.1f} {s['convexity']:>6.3f} {s['meshed']:>6.3f} {s['sj_mean']:>7.4f} "
            f"{s['sj_min']:>7.4f} {s['irregular']:>6.4f} {agent} {s['seconds']:>7.1f}")


CSV_FIELDS = ("set", "domain", "holes", "nodes", "method", "success", "blocks", "min_angle", "convexity",
              "agent", "fallback", "meshed", "quads", "sj_min", "sj_mean", "irregular", "seconds", "error")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.evaluate hole", description=__doc__.split("\n")[0])
    p.add_argument("--weights", default=None, help="actor file (default $DMSH_HOLE_WEIGHTS, else agents/weights/hole.pt)")
    p.add_argument("--samples", type=int, default=0, help="K: also the agent with K sampled candidates (best env reward kept)")
    p.add_argument("--domains", type=int, default=40, help="generated held-out domains")
    p.add_argument("--seed", type=int, default=None, help="their generator seed (default agents.hole.train.HELD_OUT_SEED)")
    p.add_argument("--cache", default=str(CACHE), help="the corpus's holed faces, dumped once to this .npz")
    p.add_argument("--corpus", default=str(CORPUS), help="folder of STEP parts")
    p.add_argument("--corpus-domains", type=int, default=0, help="only this many corpus faces, spread evenly over the list (0: all)")
    p.add_argument("--no-corpus", action="store_true", help="the generated set only")
    p.add_argument("--csv", default=None, help="per-domain rows to this CSV")
    p.add_argument("--json", default=None, help="the summary to this JSON")
    p.add_argument("--quiet", action="store_true", help="no per-domain lines")
    a = p.parse_args(argv)
    if a.samples < 0 or a.domains < 0 or a.corpus_domains < 0:
        p.error("--samples, --domains and --corpus-domains must be 0 or more")
    from agents.hole.chooser import load_chooser
    from agents.hole.domains import generated_domains
    from dmsh_cad.errors import DmshError

    try:
        load_chooser(a.weights)
    except DmshError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    seed = held_out_seed() if a.seed is None else a.seed
    sets = {"generated": generated_domains(seed, a.domains)}
    failed_models: dict[str, str] = {}
    if not a.no_corpus:
        corpus, failed_models = corpus_domains(Path(a.cache), Path(a.corpus))
        if a.corpus_domains and a.corpus_domains < len(corpus):  # spread over the models
            pick = np.unique(np.linspace(0, len(corpus) - 1, a.corpus_domains).round().astype(int))
            corpus = [corpus[k] for k in pick]
        sets["corpus"] = corpus
    print(f"generated: {len(sets['generated'])} domains of seed {seed}"
          + (f"; corpus: {len(sets['corpus'])} holed faces ({a.cache})" if "corpus" in sets else ""))
    for model, why in failed_models.items():
        print(f"corpus model {model} not dumped: {why}")

    def tick(name, method, row):
        if a.quiet:
            return
        what = (f"error {row['error']}" if "error" in row else
                f"blocks {row['blocks']} success {int(row['success'])} sj {row['sj_mean']:.3f}/{row['sj_min']:.3f}")
        print(f"  {name:<10} {method:<10} {row['domain'][:40]:<40} {what}  {row['seconds']:.1f}s", flush=True)

    rows = evaluate_hole(sets, a.weights, a.samples, tick)
    print(HEAD)
    summary: dict = {"weights": a.weights, "samples": a.samples, "seed": seed, "sets": {}}
    for name, by_method in rows.items():
        summary["sets"][name] = {}
        for method, rs in by_method.items():
            s = summarize(rs)
            summary["sets"][name][method] = s
            print(format_row(name, method, s))
    for name, by_method in rows.items():
        for method, rs in by_method.items():
            for r in rs:
                if "error" in r:
                    print(f"failed: {name} {method} {r['domain']}: {r['error']}")
    if a.csv:
        with open(a.csv, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CSV_FIELDS, extrasaction="ignore")
            w.writeheader()
            for name, by_method in rows.items():
                for method, rs in by_method.items():
                    for r in rs:
                        w.writerow({**{k: (f"{v:.5f}" if isinstance(v, float) else v) for k, v in r.items()}, "set": name, "method": method})
    if a.json:
        Path(a.json).write_text(json.dumps(summary, indent=2, default=float))
    return 0
