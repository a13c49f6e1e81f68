"""Ship a trained meshing agent: ``python -m agents.ship mesher --run-dir runs/mesher-main``

Copies the run's actor (its final ``mesher.pt``, or with ``--from-checkpoint`` the actor of its
last checkpoint) to ``agents/weights/mesher.pt`` and writes the model card
``agents/weights/mesher.json`` beside it: the exact training command, steps, seed, wall time,
parameter counts, the learning curve (per window of steps: episodes, share finished, mean return;
the validation points) and the held-out evaluation of :mod:`agents.evaluate` (agent alone and the
expert, per domain and summarised). Both files are written atomically.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np


def _curve(progress: Path, window: int = 25_000) -> list[dict]:
    rows = list(csv.DictReader(progress.open()))
    out, cur = [], []
    for r in rows:
        cur.append(r)
        if int(r["step"]) // window != int(cur[0]["step"]) // window or r is rows[-1]:
            out.append({
                "steps_to": int(r["step"]),
                "phase": int(r["phase"]),
                "episodes": len(cur),
                "finished": round(float(np.mean([int(c["ep_finished"]) for c in cur])), 3),
                "mean_return": round(float(np.mean([float(c["ep_return"]) for c in cur])), 2),
                "wall_s": round(float(r["wall_s"]), 0),
            })
            cur = []
    return out


def ship_hole(argv) -> int:
    """``python -m agents.ship hole --run-dir RUN --evaluation EVAL.json [--ablation RUN2 ...]``:
    the run's best-validation actor (``RUN/hole.pt``, or ``--actor``) to ``agents/weights/hole.pt``,
    its card to ``hole.json`` with the learning curve (``RUN/progress.csv``), the curves of the
    ablation runs and the held-out evaluation (the ``--json`` of ``python -m agents.evaluate
    hole``)."""
    import shutil

    p = argparse.ArgumentParser(prog="python -m agents.ship hole")
    p.add_argument("--run-dir", required=True)
    p.add_argument("--actor", default=None, help="ship this actor of the run instead of its hole.pt")
    p.add_argument("--evaluation", required=True, help="the JSON summary of python -m agents.evaluate hole")
    p.add_argument("--ablation", nargs="*", default=[], help="other runs whose curves go on the card")
    p.add_argument("--note", default="", help="a free-text paragraph for the card")
    p.add_argument("--command", default=None, help="the command that makes this actor (default: the run's)")
    a = p.parse_args(argv)
    run = Path(a.run_dir)
    actor = Path(a.actor) if a.actor else run / "hole.pt"
    card = json.loads(actor.with_suffix(".json").read_text())
    meta_file = run / "checkpoint" / "meta.json"  # absent where a run stopped before its first
    meta = json.loads(meta_file.read_text()) if meta_file.exists() else {"steps": card["steps"], "wall_s": card["wall_s"]}

    def curve(r: Path) -> list[dict]:
        f = r / "progress.csv"
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f.open())] if f.exists() else []

    if a.command:
        card["trained_by"] = a.command
    card.update(
        weights="agents/weights/hole.pt",
        resume_with=card["trained_by"] + " --resume",
        run_steps=int(meta["steps"]), run_wall_s=round(float(meta["wall_s"]), 0),
        learning_curve=curve(run),
        ablations={str(r): {"checkpoint": json.loads((Path(r) / "checkpoint" / "meta.json").read_text())
                            if (Path(r) / "checkpoint" / "meta.json").exists() else None,
                            "card": json.loads(next(Path(r).glob("*.json")).read_text()) if any(Path(r).glob("*.json")) else None,
                            "curve": curve(Path(r))}
                   for r in a.ablation},
        training_domains="generated afresh at every reset (agents/hole/domains.py, seeded by the env)",
        held_out_domains="generator seed 2024 (agents.hole.train.HELD_OUT_SEED) and the holed faces of ../shared/step-corpus",
        evaluation_command="python -m agents.evaluate hole --samples 4 --json EVAL.json",
        evaluation=json.loads(Path(a.evaluation).read_text()),
        note=a.note,
    )
    out = Path(__file__).parent / "weights" / "hole.pt"
    tmp = out.with_suffix(".pt.tmp")
    shutil.copyfile(actor, tmp)
    os.replace(tmp, out)
    tmpj = out.with_suffix(".json.tmp")
    tmpj.write_text(json.dumps(card, indent=2, default=float) + "\n")
    os.replace(tmpj, out.with_suffix(".json"))
    print(f"shipped {out} ({card['steps']} steps of {card['run_steps']})")
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "hole":
        return ship_hole(argv[1:])
    if not argv or argv[0] != "mesher":
        print("usage: python -m agents.ship mesher|hole --run-dir DIR", file=sys.stderr)
        return 2
    p = argparse.ArgumentParser(prog="python -m agents.ship mesher")
    p.add_argument("--run-dir", required=True)
    p.add_argument("--from-checkpoint", action="store_true")
    p.add_argument("--actor", default=None, help="ship this actor file (a snapshot of the run) instead")
    p.add_argument("--command", default=None, help="the training command to record (default from args.json)")
    p.add_argument("--note", default="", help="a free-text line for the card")
    p.add_argument("--extra", default=None, help="a JSON object merged into the card")
    a = p.parse_args(argv[1:])
    import torch

    from agents.evaluate import evaluate_mesher, summarize
    from agents.mesher.policy import WEIGHTS, export_numpy
    from agents.mesher.psac import PSAC

    run = Path(a.run_dir)
    args = json.loads((run / "args.json").read_text())
    if a.actor:
        sd = torch.load(a.actor, map_location="cpu", weights_only=True)
        prog = list(csv.DictReader((run / "progress.csv").open()))
        row = next(r for r in prog if int(r["step"]) >= int(sd["steps"]))
        state = {"step": sd["steps"], "episode": int(row["episode"]), "wall": float(row["wall_s"])}
    elif a.from_checkpoint:
        ck = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
        sd = {"config": ck["agent"]["config"], "actor": ck["agent"]["actor"],
              "steps": ck["state"]["step"], "seed": args["seed"]}
        state = ck["state"]
    else:
        sd = torch.load(run / "mesher.pt", map_location="cpu", weights_only=True)
        state = json.loads((run / "summary.json").read_text())
        state = {"step": state["steps"], "episode": state["episodes"], "wall": state["wall_s"]}
    WEIGHTS.parent.mkdir(parents=True, exist_ok=True)
    tmp = WEIGHTS.with_suffix(".tmp")
    torch.save(sd, tmp)
    os.replace(tmp, WEIGHTS)
    export_numpy(WEIGHTS)  # the workers' copy, read without torch

    cfg = PSAC.config_from(sd)
    agent = PSAC(cfg)
    rows = evaluate_mesher(weights=WEIGHTS)
    both = {r["domain"] for r, e in zip(rows["agent"], rows["expert"]) if r["finished"] and e["finished"]}

    def table(rs):
        return [{"domain": r["domain"], "nodes": r["nodes"], "finished": r["finished"], "attempts": r["attempts"],
                 "quads": int(len(r["sj"])) if r["finished"] else 0,
                 "min": round(float(r["sj"].min()), 4) if r["finished"] else None,
                 "mean": round(float(r["sj"].mean()), 4) if r["finished"] else None,
                 "variance": round(float(r["sj"].var()), 5) if r["finished"] else None,
                 "steps": r["steps"], "seconds": round(r["seconds"], 2)} for r in rs]

    card_extra = json.loads(a.extra) if a.extra else {}
    cmd = a.command or ("python -m agents.train mesher " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in args.items() if not isinstance(v, bool) or v))
    card = {
        "name": "dmsh-cad meshing agent (P-SAC)",
        "weights": "agents/weights/mesher.pt",
        "numpy_copy": "agents/weights/mesher.npz: the same actor arrays for numpy alone, with the SHA-256 of "
                      "mesher.pt (python -m agents.mesher.policy; python -m agents.ship mesher writes it)",
        "trained_by": cmd,
        "resume_with": cmd + " --resume",
        "steps": int(state["step"]),
        "episodes": int(state["episode"]),
        "seed": int(args["seed"]),
        "wall_s": round(float(state["wall"]), 0),
        "machine": "2 CPU cores (one training thread), no GPU",
        "actor_parameters": sum(p.numel() for p in agent.actor.parameters()),
        "critic_parameters_online": sum(p.numel() for p in agent.critics.parameters()),
        "config": sd["config"],
        "training_domains": "phase 1: unit square, 3-10 segments per side; phase 2: generated domains "
                            "(agents/mesher/domains.py) and agents.mesher.domains.TRAIN_SHARED",
        "held_out_domains": "agents.mesher.domains.HELD_OUT (FreeMesh-RL, MIT; never drawn in training)",
        "evaluation_command": "python -m agents.evaluate mesher",
        "evaluation_note": "agent alone (deterministic, then up to 2 sampled retries), no fallback; quality "
                           "= scaled Jacobian after the pipeline's smoothing, over all quads of the "
                           "finished domains",
        "evaluation": {
            "agent": summarize(rows["agent"]),
            "expert": summarize(rows["expert"]),
            "agent_on_common": summarize(rows["agent"], both),
            "expert_on_common": summarize(rows["expert"], both),
        },
        "per_domain": {"agent": table(rows["agent"]), "expert": table(rows["expert"])},
        "learning_curve": _curve(run / "progress.csv") if (run / "progress.csv").exists() else [],
        "note": a.note,
        **card_extra,
    }
    out = WEIGHTS.with_suffix(".json")
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(card, indent=2))
    os.replace(tmp, out)
    ev = card["evaluation"]
    print(f"shipped {WEIGHTS} ({card['steps']} steps): agent completion {ev['agent']['completion']:.3f} "
          f"mean {ev['agent']['mean']:.4f}; expert completion {ev['expert']['completion']:.3f} "
          f"mean {ev['expert']['mean']:.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
