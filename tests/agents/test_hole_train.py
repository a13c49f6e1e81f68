"""The hole agent's training (agents.hole.train): a short real run with the warm start,
stopped and resumed; the shipped-actor rebuild (HolePolicy) acts as SB3's own actor does."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")

from agents.envs.hole_env import HoleEnv  # noqa: E402
from agents.hole.domains import generated_domains  # noqa: E402
from agents.hole.networks import HoleActor, HoleConfig, HolePolicy  # noqa: E402
from agents.hole.train import HoleArgs, behaviour_clone, train_hole  # noqa: E402


def small(tmp_path, **kw) -> HoleArgs:
    base = dict(
        run_dir=str(tmp_path / "run"), total_steps=24, image_size=32, channels="4,8,8",
        features_dim=32, batch_size=8, buffer_size=500, learning_starts=8, eval_every=12,
        ckpt_every=12, eval_domains=2, bc_demo_steps=16, bc_steps=5,
    )
    base.update(kw)
    return HoleArgs(**base)


def test_a_run_checkpoints_resumes_and_ships_an_actor_that_acts_like_sb3s(tmp_path):
    from stable_baselines3 import SAC

    args = small(tmp_path)
    train_hole(args)
    run = tmp_path / "run"
    meta = json.loads((run / "checkpoint" / "meta.json").read_text())
    assert meta["steps"] == 24 and meta["bc"]["demo_steps"] == 16
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["steps"]) for r in rows] == [12, 24]
    # resumed: the same model and buffer go on to 36 steps
    train_hole(small(tmp_path, total_steps=36, resume=True))
    meta = json.loads((run / "checkpoint" / "meta.json").read_text())
    assert meta["steps"] == 36 and meta["wall_s"] > 0
    assert [int(r["steps"]) for r in csv.DictReader(open(run / "progress.csv"))] == [12, 24, 36]
    model = SAC.load(run / "checkpoint" / "model.zip", device="cpu")
    card = json.loads((run / "last.json").read_text())
    assert card["steps"] == 36 and card["config"]["image_size"] == 32
    # the rebuilt actor gives SB3's deterministic action for the same observation
    policy = HolePolicy.load(run / "last.pt")
    env = HoleEnv(image_size=32)
    for d in generated_domains(5, 3):
        obs, _ = env.reset(options={"domain": d})
        ours = policy.act(obs)
        theirs, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(ours, theirs, atol=1e-5)
        assert policy.act(obs, deterministic=False, n=4).shape == (4, 2)


def test_behaviour_cloning_moves_the_actor_to_the_chooser(tmp_path):
    from stable_baselines3 import SAC

    from agents.hole.networks import DualViewEncoder
    from agents.hole.train import collect_demos, make_env

    args = small(tmp_path)
    env = make_env(args, 0)
    model = SAC("CnnPolicy", env, buffer_size=200, batch_size=16, device="cpu", seed=0,
                policy_kwargs=dict(features_extractor_class=DualViewEncoder,
                                   features_extractor_kwargs=dict(features_dim=32, channels=(4, 8, 8)),
                                   net_arch=[32, 32], share_features_extractor=False, normalize_images=False))
    collect_demos(model, env, 64)
    losses = behaviour_clone(model, 150, 16, augment=False)
    assert np.mean(losses[-10:]) < 0.5 * np.mean(losses[:10])


def test_a_random_actor_round_trips_through_its_file(tmp_path):
    from agents.hole.networks import save_actor

    config = HoleConfig(image_size=32, channels=(4, 8, 8), features_dim=32, net_arch=(16,))
    torch.manual_seed(0)
    actor = HoleActor(config)
    save_actor(actor.state_dict(), tmp_path / "hole.pt", config, {"name": "test"})
    back = HolePolicy.load(tmp_path / "hole.pt")
    obs = (np.random.default_rng(0).random((2, 32, 32)) > 0.5).astype(np.uint8)
    with torch.no_grad():
        want = actor(torch.as_tensor(obs[None]), deterministic=True).numpy()[0]
    np.testing.assert_allclose(back.act(obs), want, atol=1e-6)
    assert np.all(np.abs(back.act(obs)) <= 1)


def test_the_symmetries_turn_the_views_and_the_rays_alike():
    """A quarter turn and a mirror of the views are the views of the turned and mirrored
    domain, and the rays turn with them."""
    from agents.hole.domains import HoledDomain
    from agents.hole.train import bc_loss, dihedral

    env = HoleEnv(image_size=48)
    d = generated_domains(777, 1)[0]
    obs, _ = env.reset(options={"domain": d})
    a = torch.tensor([[0.25, -0.6]])
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    turned, _ = env.reset(options={"domain": HoledDomain(points=d.points @ R.T, loops=d.loops, size=d.size)})
    o, b = dihedral(torch.as_tensor(obs[None]), a, k=1, flip=False)
    assert (o[0].numpy() != turned).mean() < 0.05 < (obs != turned).mean()
    np.testing.assert_allclose(b.numpy(), [[0.75, -0.1]], atol=1e-6)
    _, m = dihedral(torch.as_tensor(obs[None]), a, k=0, flip=True)
    np.testing.assert_allclose(m.numpy(), [[0.75, -0.4]], atol=1e-6)  # pi - theta
    # the loss is blind to the wrap and to the order of the rays
    assert float(bc_loss(torch.tensor([[0.999, 0.2]]), torch.tensor([[0.2, -0.999]]))) < 1e-4
    assert float(bc_loss(torch.tensor([[0.5, 0.2]]), torch.tensor([[0.2, -0.5]]))) > 1.0


def test_a_frozen_actor_stays_the_cloned_one_while_the_critics_learn(tmp_path):
    """--actor-freeze-steps: through the frozen steps the actor is the cloned one, bit for bit
    (its file after cloning is the run's last), while the critics move; a low initial
    temperature is taken as SB3's auto_<value>."""
    from stable_baselines3 import SAC

    args = small(tmp_path, total_steps=12, actor_freeze_steps=12, ent_coef="auto_0.01", eval_every=100)
    train_hole(args)
    run = tmp_path / "run"
    cloned = torch.load(run / "hole.pt", weights_only=True)
    last = torch.load(run / "last.pt", weights_only=True)
    assert cloned.keys() == last.keys()
    assert all(torch.equal(cloned[k], last[k]) for k in cloned)
    model = SAC.load(run / "checkpoint" / "model.zip", device="cpu")
    assert model.num_timesteps == 12
    assert model.critic.optimizer.state_dict()["state"]  # the critics did train: Adam has their moments
    steps = {int(st["step"]) for st in model.actor.optimizer.state_dict()["state"].values()}
    assert steps == {args.bc_steps}  # and the actor stepped in the cloning only
    assert json.loads((run / "last.json").read_text())["args"]["ent_coef"] == "auto_0.01"
