"""P-SAC: entropy targets, the squashed Gaussian, masking, learning on a bandit, numpy inference,
and exact resume of the training loop."""

import math

import numpy as np
import pytest
import torch

from agents.mesher.policy import MesherPolicy
from agents.mesher.psac import PSAC, Actor, PSACConfig, binary_entropy, parameter_count


def _batch(n, k, reward=None, seed=0, dims=(0, 2)):
    g = torch.Generator().manual_seed(seed)
    return {
        "obs": torch.randn(n, 19, generator=g),
        "mask": torch.ones(n, len(dims), dtype=torch.bool),
        "type": torch.full((n,), k, dtype=torch.int64) if isinstance(k, int) else k,
        "param": torch.rand(n, max(dims), generator=g) * 2 - 1,
        "reward": torch.zeros(n) if reward is None else reward,
        "next_obs": torch.randn(n, 19, generator=g),
        "next_mask": torch.ones(n, len(dims), dtype=torch.bool),
        "done": torch.ones(n),
    }


def test_target_entropies():
    # -(0.18 ln 0.18 + 0.82 ln 0.82) = 0.30866 + 0.16273
    assert binary_entropy(0.18) == pytest.approx(0.471389, abs=1e-5)
    cfg = PSACConfig()
    assert cfg.target_entropy_disc == pytest.approx(0.471389, abs=1e-5)
    assert cfg.target_entropy_cont == -2.0


def test_actor_is_about_100k_parameters():
    agent = PSAC(PSACConfig())
    assert 80_000 < parameter_count(agent.actor) < 130_000
    assert len(agent.critics) == 2  # Q0(s) and Q1(s, z), each a twin


def test_squashed_gaussian_log_density_matches_torch():
    torch.manual_seed(0)
    mean, log_std = torch.randn(50, 2), torch.randn(50, 2) * 0.5
    z, logp = Actor.squash(mean, log_std)
    base = torch.distributions.Normal(mean, log_std.exp())
    dist = torch.distributions.TransformedDistribution(base, [torch.distributions.TanhTransform()])
    ref = dist.log_prob(z.clamp(-0.999999, 0.999999)).sum(-1)
    ok = z.abs().max(-1).values < 0.999
    torch.testing.assert_close(logp[ok], ref[ok], atol=2e-3, rtol=1e-3)


def test_masked_loss_updates_only_the_critic_of_the_type_taken():
    torch.manual_seed(0)
    agent = PSAC(PSACConfig())
    before = [p.detach().clone() for p in agent.critics[1].parameters()]
    before0 = [p.detach().clone() for p in agent.critics[0].parameters()]
    agent.update(_batch(32, 0, torch.ones(32)))
    assert all(torch.equal(a, b) for a, b in zip(before, agent.critics[1].parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(before0, agent.critics[0].parameters()))


def test_mask_is_respected_when_acting():
    agent = PSAC(PSACConfig())
    obs = np.random.default_rng(0).normal(size=(64, 19))
    mask = np.tile([False, True], (64, 1))
    k, z = agent.act(obs, mask)
    assert (k == 1).all() and np.abs(z).max() <= 1
    k, _ = agent.act(obs, mask, deterministic=True)
    assert (k == 1).all()


def test_a_third_action_type_is_one_more_logit_and_critic():
    cfg = PSACConfig(param_dims=(0, 2, 3))
    agent = PSAC(cfg)
    assert agent.actor.logits.out_features == 3 and len(agent.critics) == 3
    k = torch.tensor([0, 1, 2] * 10)
    m = agent.update(_batch(30, k, torch.randn(30), dims=cfg.param_dims))
    assert np.isfinite(list(m.values())).all()
    kk, z = agent.act(np.zeros((5, 19)), np.ones((5, 3), bool))
    assert z.shape == (5, 3)


def test_learns_the_better_type_on_a_one_step_bandit():
    """Stitching pays 1, creation pays 0, episodes of one step: pi(stitch) must grow, Q0 -> 1."""
    torch.manual_seed(0)
    agent = PSAC(PSACConfig(init_alpha=0.05, actor_lr=1e-3, critic_lr=1e-3))
    g = torch.Generator().manual_seed(1)
    for i in range(300):
        k = torch.randint(0, 2, (64,), generator=g)
        agent.update(_batch(64, k, (k == 0).float(), seed=i))
    obs = torch.randn(200, 19)
    logits, _ = agent.actor(obs)
    assert torch.softmax(logits, -1)[:, 0].mean() > 0.8
    q1, q2 = agent.critics[0](obs)
    assert float(torch.min(q1, q2).mean().detach()) == pytest.approx(1.0, abs=0.2)


def test_numpy_policy_equals_torch_deterministic_action():
    torch.manual_seed(3)
    agent = PSAC(PSACConfig())
    pol = MesherPolicy.from_actor_state(
        {"actor_hidden": agent.cfg.actor_hidden, "param_dims": agent.cfg.param_dims}, agent.actor.state_dict()
    )
    obs = np.random.default_rng(0).normal(size=(40, 19)).astype(np.float32)
    mask = np.random.default_rng(1).random((40, 2)) < 0.8
    k1, z1 = agent.act(obs, mask, deterministic=True)
    k2, z2 = pol.act(obs, mask)
    np.testing.assert_array_equal(k1, k2)
    sel = k1 == 1
    np.testing.assert_allclose(z1[sel], z2[sel], atol=1e-5)


def test_training_resumes_exactly(tmp_path):
    from agents.train import MesherArgs, train_mesher

    common = dict(total_steps=700, phase1_steps=300, learning_starts=200, batch_size=32,
                  buffer_size=5000, pool_generated=2, ckpt_every=250, eval_every=10**9, log_every=100)
    a = train_mesher(MesherArgs(run_dir=str(tmp_path / "a"), **common))
    # the same run in two pieces: stopped by a checkpoint interval, then resumed
    b = train_mesher(MesherArgs(run_dir=str(tmp_path / "b"), **{**common, "total_steps": 400}))
    b = train_mesher(MesherArgs(run_dir=str(tmp_path / "b"), resume=True, **common))
    sa, sb = torch.load(a), torch.load(b)
    assert sa["steps"] == sb["steps"]
    for key in sa["actor"]:
        torch.testing.assert_close(sa["actor"][key], sb["actor"][key], rtol=0, atol=0)


def test_warm_start_fills_the_buffer_and_clones_the_expert(tmp_path):
    from agents.train import MesherArgs, train_mesher

    out = train_mesher(MesherArgs(run_dir=str(tmp_path / "bc"), total_steps=1, phase1_steps=1,
                                  learning_starts=10**6, bc_demo_steps=300, bc_steps=200, batch_size=64,
                                  buffer_size=2000, pool_generated=2, eval_every=10**9))
    sd = torch.load(out)
    pol = MesherPolicy.from_actor_state(sd["config"], sd["actor"])
    from agents.mesher.domains import unit_square
    from agents.mesher.policy import mesh_loops

    ((P, Q, res),) = mesh_loops([unit_square(4)], pol, retries=0)
    assert res["steps"] > 0 and math.isfinite(res["return"])


def test_phase2_options_rehearse_snapshot_and_set_the_targets(tmp_path):
    """Phase 2 with rehearsal on squares, the bagging turned round and lower target entropies:
    the log says which episodes were squares (domain -1), the actor is kept every
    ``snapshot_every`` steps and loads, and the targets are those asked for."""
    import csv

    from agents.train import MesherArgs, train_mesher

    run = tmp_path / "p2"
    out = train_mesher(MesherArgs(run_dir=str(run), total_steps=600, phase1_steps=100, learning_starts=100,
                                  batch_size=32, buffer_size=5000, pool_generated=2, eval_every=10**9,
                                  log_every=100, phase2_squares=0.8, bag_sign=1.0, snapshot_every=200,
                                  disc_prior=0.05, cont_entropy_per_dim=-2.0))
    rows = list(csv.DictReader(open(run / "progress.csv")))
    phase2 = [r for r in rows if r["phase"] == "2"]
    assert phase2 and {r["domain"] == "-1" for r in phase2} == {True, False}
    assert all(r["domain"] == "-1" for r in rows if r["phase"] == "1")
    snaps = sorted((run / "snapshots").glob("actor_*.pt"))
    assert len(snaps) >= 2
    for s in snaps:
        MesherPolicy.load(s)
    cfg = torch.load(out)["config"]
    assert cfg["disc_prior"] == 0.05 and cfg["cont_entropy_per_dim"] == -2.0
    from agents.mesher.psac import PSACConfig

    assert PSACConfig(cont_entropy_per_dim=-2.0).target_entropy_cont == -4.0


def test_resuming_a_log_of_older_columns_rewrites_its_header(tmp_path):
    from agents.train import PROGRESS_COLUMNS, _progress_log

    path = tmp_path / "progress.csv"
    old = [c for c in PROGRESS_COLUMNS if c != "domain"]
    path.write_text(",".join(old) + "\n" + ",".join(str(i) for i in range(len(old))) + "\n")
    fh = _progress_log(path, resume=True)
    fh.write(",".join("x" for _ in PROGRESS_COLUMNS) + "\n")
    fh.close()
    import csv

    rows = list(csv.DictReader(open(path)))
    assert list(rows[0]) == PROGRESS_COLUMNS
    assert rows[0]["step"] == "0" and rows[0]["domain"] == "" and rows[0]["ep_return"] == str(old.index("ep_return"))
    assert rows[1]["domain"] == "x"
    assert _progress_log(path, resume=False).close() is None and path.read_text().strip() == ",".join(PROGRESS_COLUMNS)
