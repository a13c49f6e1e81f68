"""The block agent's training (agents.block.train on agents.sac_runs): a short real run with
the warm start, resumed; the rebuilt actor (BlockPolicy) acts as SB3's own does."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents.block.domains import concave_domains  # noqa: E402
from agents.block.networks import BlockPolicy  # noqa: E402
from agents.block.train import BlockArgs, train_block  # noqa: E402
from agents.envs.block_env import BlockEnv  # noqa: E402


def small(tmp_path, **kw) -> BlockArgs:
    base = dict(
        run_dir=str(tmp_path / "run"), total_steps=20, image_size=32, channels="4,8,8", vector_width=16,
        features_dim=32, batch_size=8, buffer_size=500, learning_starts=8, eval_every=10,
        ckpt_every=10, eval_domains=2, bc_demo_steps=24, bc_steps=20,
    )
    base.update(kw)
    return BlockArgs(**base)


def test_a_block_run_clones_checkpoints_resumes_and_ships_an_actor_that_acts_like_sb3s(tmp_path):
    from stable_baselines3 import SAC

    train_block(small(tmp_path))
    run = tmp_path / "run"
    meta = json.loads((run / "checkpoint" / "meta.json").read_text())
    assert meta["steps"] == 20 and meta["bc"]["demo_steps"] == 24
    assert meta["bc"]["validation"]["return"] > -1e9
    train_block(small(tmp_path, total_steps=30, resume=True))
    assert [int(r["steps"]) for r in csv.DictReader(open(run / "progress.csv"))] == [10, 20, 30]
    card = json.loads((run / "last.json").read_text())
    assert card["steps"] == 30 and card["config"]["vector_width"] == 16
    assert "agents.train block" in card["trained_by"]
    model = SAC.load(run / "checkpoint" / "model.zip", device="cpu")
    policy = BlockPolicy.load(run / "last.pt")
    env = BlockEnv(image_size=32)
    for d in concave_domains(9, 3):
        obs, _ = env.reset(options={"domain": d})
        theirs, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(policy.act(obs), theirs, atol=1e-5)


def test_the_evaluation_compares_the_agent_the_splitter_and_no_decomposition(tmp_path):
    from agents.block.evaluate import evaluate_block, main, table
    from agents.hole.domains import holed_domain

    train_block(small(tmp_path, total_steps=10))
    L = holed_domain(np.array([(0, 0), (1, 0), (1, 0.4), (0.4, 0.4), (0.4, 1), (0, 1)]), [], 1 / 12, "L")
    rows = evaluate_block({"tiny": [L]}, tmp_path / "run" / "last.pt")
    assert set(rows["tiny"]) == {"agent", "geometric", "none"}
    geo = rows["tiny"]["geometric"]["auto"][0]
    assert geo["blocks"] == 2 and geo["meshed"] and geo["sj"].min() > 0
    lines, summary = table(rows)
    assert len(lines) == 1 + 3 * 2 and summary["tiny"]["none"]["auto"]["done"] == 1.0
    assert main(["--weights", str(tmp_path / "missing.pt"), "--domains", "1", "--no-freemesh"]) == 2


def test_interleaved_cloning_keeps_its_demonstrations_apart_and_across_a_resume(tmp_path):
    import pickle

    train_block(small(tmp_path, total_steps=12, bc_interleave=2, actor_freeze_steps=4))
    ckpt = tmp_path / "run" / "checkpoint"
    with open(ckpt / "demos.pkl", "rb") as fh:
        demos = pickle.load(fh)
    assert demos.size() == 24  # the 24 demonstrations only, none of the agent's steps
    train_block(small(tmp_path, total_steps=20, bc_interleave=2, resume=True))
    assert json.loads((ckpt / "meta.json").read_text())["steps"] == 20
    assert json.loads((tmp_path / "run" / "last.json").read_text())["args"]["bc_interleave"] == 2
