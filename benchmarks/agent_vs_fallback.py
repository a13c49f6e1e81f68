"""The shipped meshing agent against the cleaned fallback on the real blocks of CAD faces.

    python benchmarks/agent_vs_fallback.py [MODEL.step ...] [--min-nodes 40] [--max-nodes 160]
        [--csv OUT.csv]

Whether a face block is better meshed by the learned advancing-front agent or by the
non-learned fallback (triangulation, recombination, topological clean-up, repair): the question
behind the block agent's "large blocks" item (split big blocks so that the meshing agent meshes
them). The blocks are the pipeline's own (:func:`agents.dump_blocks.dump_blocks`: each cuttable
face as one planar block on the sizing stage's sampling); those with one loop and a boundary
node count in ``[min-nodes, max-nodes]`` (the agent's range in ``"auto"``) are meshed by both
methods, 2D only. Per model and pooled over the blocks that both finish: the agent's completion
rate, the mean of the per-block minimum scaled Jacobian, the mean scaled Jacobian over all
quads, and the irregular share (interior nodes of valence other than 4, pooled), and the seconds
each method took. Default models: the samples and ``../shared/step-corpus``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench_csv import write_rows  # noqa: E402

from agents.dump_blocks import dump_blocks  # noqa: E402
from agents.geometry.quality import irregular_share, scaled_jacobian  # noqa: E402
from dmsh_cad.errors import MeshingError  # noqa: E402
from dmsh_cad.planar import METHODS, mesh_regions_agent  # noqa: E402

CORPUS = ROOT.parent / "shared" / "step-corpus"


def default_models() -> list[Path]:
    models = sorted((ROOT / "samples" / "step").glob("*.st*p"))
    if CORPUS.is_dir():
        names = {p.name for p in models}  # the samples copy a few corpus files: each model once
        models += sorted(p for p in CORPUS.iterdir() if p.suffix.lower() in (".step", ".stp") and p.name not in names)
    return models


def irregular_counts(quads: np.ndarray, n_boundary: int) -> tuple[int, int]:
    """(irregular, interior) node counts of a block mesh whose first ``n_boundary`` nodes are
    its boundary: :func:`irregular_share` times the interior nodes, so that blocks pool."""
    interior = int(np.sum(np.unique(quads) >= n_boundary))
    return int(round(irregular_share(quads) * interior)), interior


def blocks_of(path: Path, lo: int, hi: int) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    domains, _left_out, _size = dump_blocks(path)
    return [
        (d.points, [np.asarray(lp, dtype=np.int64) for lp in d.loops])
        for d in domains
        if len(d.loops) == 1 and lo <= len(d.points) <= hi
    ]


def compare(blocks) -> dict:
    """Both methods on ``blocks``: per method the finished meshes, and the seconds."""
    t = time.perf_counter()
    agent = mesh_regions_agent(blocks)
    t_agent = time.perf_counter() - t
    fallback, t = [], time.perf_counter()
    for points, loops in blocks:
        try:
            fallback.append(METHODS["fallback"](points, loops))
        except MeshingError as exc:
            fallback.append(exc)
    t_fallback = time.perf_counter() - t
    return {"agent": agent, "fallback": fallback, "seconds": (t_agent, t_fallback)}


def summary(meshes, n_boundary) -> dict:
    mins, sj, irr, inner = [], [], 0, 0
    for (P, Q), nb in zip(meshes, n_boundary):
        s = scaled_jacobian(P, Q)
        mins.append(float(s.min()))
        sj.append(s)
        i, n = irregular_counts(Q, nb)
        irr, inner = irr + i, inner + n
    return {
        "mean_min": float(np.mean(mins)) if mins else float("nan"),
        "mean": float(np.concatenate(sj).mean()) if sj else float("nan"),
        "irregular": irr / inner if inner else float("nan"),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("models", nargs="*", type=Path)
    parser.add_argument("--min-nodes", type=int, default=40)
    parser.add_argument("--max-nodes", type=int, default=160)
    parser.add_argument("--csv", type=Path, default=None)
    args = parser.parse_args(argv)
    models = args.models or default_models()
    head = f"{'model':34s} {'blocks':>6s} {'agent ok':>8s} | {'min':>6s} {'mean':>6s} {'irreg':>6s} {'s':>6s} | {'min':>6s} {'mean':>6s} {'irreg':>6s} {'s':>6s}"
    print(f"{'':51s}| {'meshing agent':^27s} | {'fallback (cleaned)':^27s}")
    print(head)
    print("-" * len(head))
    rows, pooled = [], {"agent": [], "fallback": [], "nb": []}
    for path in models:
        blocks = blocks_of(path, args.min_nodes, args.max_nodes)
        if not blocks:
            continue
        got = compare(blocks)
        both = [
            i for i in range(len(blocks))
            if not isinstance(got["agent"][i], MeshingError) and not isinstance(got["fallback"][i], MeshingError)
        ]
        nb = [len(blocks[i][0]) for i in both]
        a = summary([got["agent"][i] for i in both], nb)
        f = summary([got["fallback"][i] for i in both], nb)
        pooled["agent"] += [got["agent"][i] for i in both]
        pooled["fallback"] += [got["fallback"][i] for i in both]
        pooled["nb"] += nb
        done = sum(not isinstance(r, MeshingError) for r in got["agent"]) / len(blocks)
        ta, tf = got["seconds"]
        print(
            f"{path.name[:34]:34s} {len(blocks):6d} {done:8.2f} | {a['mean_min']:6.3f} {a['mean']:6.3f} {a['irregular']:6.3f} {ta:6.1f}"
            f" | {f['mean_min']:6.3f} {f['mean']:6.3f} {f['irregular']:6.3f} {tf:6.1f}",
            flush=True,
        )
        rows.append(
            {"model": path.name, "blocks": len(blocks), "both": len(both), "agent_completion": done,
             **{f"agent_{k}": v for k, v in a.items()}, "agent_seconds": ta,
             **{f"fallback_{k}": v for k, v in f.items()}, "fallback_seconds": tf}
        )
    a, f = summary(pooled["agent"], pooled["nb"]), summary(pooled["fallback"], pooled["nb"])
    print("-" * len(head))
    print(
        f"{'pooled (blocks both finish: ' + str(len(pooled['nb'])) + ')':51s}| {a['mean_min']:6.3f} {a['mean']:6.3f} {a['irregular']:6.3f} {'':6s}"
        f" | {f['mean_min']:6.3f} {f['mean']:6.3f} {f['irregular']:6.3f}"
    )
    if args.csv and rows:
        write_rows(args.csv, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
