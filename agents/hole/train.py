"""Train the hole-decomposition agent: ``python -m agents.train hole [--options]``.

Stable-Baselines3's ``SAC`` (paper section 5.2) on :class:`agents.envs.hole_env.HoleEnv` with
the dual-stream CNN encoder of :mod:`agents.hole.networks` as the features extractor (actor and
critic each with their own instance), automatic entropy tuning, Polyak targets. Domains are
generated afresh at every reset (:func:`agents.hole.domains.generated_domain`, seeded by the
env's generator); the corpus's holed faces and the generator seed of the evaluation
(:data:`HELD_OUT_SEED`) are never trained on.

Beyond the paper, measured as an ablation: a warm start by behaviour cloning from the geometric
chooser (``--bc-demo-steps`` expert transitions put into the replay buffer, then ``--bc-steps``
gradient steps of the actor's deterministic action towards the chooser's; ``learning_starts``
is then 0, so SAC goes on from the cloned policy instead of from random actions). The cloning
loss ignores what does not change a cut, the angles' wrap at pi and the order of the two rays
(:func:`bc_loss`; a plain MSE averages the chooser's +0.99 and -0.99 into an action that cuts
nothing), and each batch is taken under a random symmetry of the square (:func:`dihedral`).

Also measured: ``--actor-freeze-steps N`` keeps the cloned actor fixed for the first N SAC steps
while the critics learn its values (SAC from a cloned actor otherwise starts from untrained
critics, whose gradient pulls the actor off the demonstrations at once), and ``--ent-coef
auto_0.01`` starts the temperature low instead of at 1 (SB3's default), which drowns a cloned
policy's small log-std in exploration.

Resumable: a checkpoint (the model with its optimisers and temperature, the replay buffer, the
counters and the wall time spent) is written every ``--ckpt-every`` steps and when ``--max-wall``
seconds are spent; ``--resume`` continues from it (the same networks, buffer and counters; the
random streams are re-seeded from the step count, so a resumed run is not bit-identical to an
uninterrupted one). TensorBoard logs go to ``RUN/tb``; ``RUN/progress.csv`` has the periodic
validation (deterministic policy on :data:`VALIDATION_SEED` domains: mean return, success,
holes cut), and the actor with the best validation return is kept as ``RUN/hole.pt`` (+ card).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.sac_runs import SacArgs, SacTask, collect_demos, train_sac
from agents.sac_runs import play as _play

__all__ = ["HoleArgs", "HOLE_TASK", "train_hole", "play", "collect_demos", "behaviour_clone", "bc_loss", "dihedral"]

VALIDATION_SEED = 777
"""Generator seed of the validation domains used to pick the checkpoint (not the held-out set)."""
HELD_OUT_SEED = 2024
"""Generator seed of the held-out evaluation domains (:mod:`agents.evaluate`): never trained on."""


@dataclass
class HoleArgs(SacArgs):
    run_dir: str = "runs/hole"
    image_size: int = 64
    no_augment: bool = False  # behaviour cloning without the square's symmetries


def _parse(argv) -> HoleArgs:
    from agents.train import _parse as parse_options

    return parse_options(HoleArgs, argv, prog="python -m agents.train hole", description=__doc__.split("\n")[0])


def config_of(args: HoleArgs):
    from agents.hole.networks import HoleConfig

    return HoleConfig(
        image_size=args.image_size,
        channels=tuple(int(c) for c in args.channels.split(",")),
        features_dim=args.features_dim,
        net_arch=(256, 256),
    )


def make_env(args: HoleArgs, seed: int):
    from stable_baselines3.common.monitor import Monitor

    from agents.envs.hole_env import HoleEnv

    env = Monitor(HoleEnv(image_size=args.image_size))
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def _holes_cut(domain, info) -> float:
    return domain.n_holes - info["holes_left"]


def play(env, act, domains) -> dict:
    """Episodes of ``act(obs, env) -> action`` on ``domains``: mean return, success share, holes
    cut per domain, steps (:func:`agents.sac_runs.play`)."""
    return _play(env, act, domains, ("holes_cut", _holes_cut))


def _validation(args: HoleArgs):
    from agents.envs.hole_env import HoleEnv
    from agents.hole.domains import generated_domains

    return HoleEnv(image_size=args.image_size), generated_domains(VALIDATION_SEED, args.eval_domains)


def dihedral(obs, actions, gen=None, k=None, flip=None):
    """A random symmetry of the square per sample (a quarter turn ``k`` after an optional
    mirror), applied to the views and to the ray angles alike: a mirror in x maps theta to
    pi - theta, a quarter turn adds pi / 2 (the views' rows run from +y down, so the picture
    turns as the plane does). Eight times the demonstrations, for free."""
    import torch

    n = len(obs)
    k = torch.randint(0, 4, (n,), generator=gen) if k is None else torch.as_tensor(k).expand(n)
    flip = torch.randint(0, 2, (n,), generator=gen).bool() if flip is None else torch.as_tensor(flip).expand(n)
    obs, theta = obs.clone(), actions * np.pi
    for kk in range(4):
        for ff in (False, True):
            sel = (k == kk) & (flip == ff)
            if not sel.any():
                continue
            o, t = obs[sel], theta[sel]
            if ff:
                o, t = o.flip(-1), np.pi - t
            obs[sel] = torch.rot90(o, kk, dims=(2, 3))
            theta[sel] = t + kk * np.pi / 2
    return obs, torch.atan2(torch.sin(theta), torch.cos(theta)) / np.pi


def bc_loss(pred, target):
    """The demonstrations' loss, blind to what does not change the cut: the angles' wrap (an
    angle near pi is the one near -pi) and the order of the two rays. Per sample the least over
    the two orders of ``sum(1 - cos(pi (a_hat - a)))``."""
    import torch

    d1 = (1 - torch.cos(np.pi * (pred - target))).sum(1)
    d2 = (1 - torch.cos(np.pi * (pred - target.flip(1)))).sum(1)
    return torch.minimum(d1, d2).mean()


def behaviour_clone(model, steps: int, batch: int, augment: bool = True, seed: int = 0, buffer=None) -> list[float]:
    """``steps`` Adam steps of the actor's deterministic action towards the demonstrations'
    (:func:`bc_loss`) in ``buffer`` (default the model's replay buffer), each batch under random
    symmetries (:func:`dihedral`) when ``augment``."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    losses = []
    actor = model.actor
    buffer = model.replay_buffer if buffer is None else buffer
    for _ in range(steps):
        data = buffer.sample(batch)
        obs, target = data.observations, data.actions
        if augment:
            obs, target = dihedral(obs, target, gen)
        loss = bc_loss(actor(obs, deterministic=True), target)
        actor.optimizer.zero_grad()
        loss.backward()
        actor.optimizer.step()
        losses.append(float(loss.detach()))
    return losses


def _policy_kwargs(config) -> dict:
    from agents.hole.networks import DualViewEncoder

    return dict(
        features_extractor_class=DualViewEncoder,
        features_extractor_kwargs=dict(features_dim=config.features_dim, channels=config.channels),
        net_arch=list(config.net_arch), share_features_extractor=False, normalize_images=False,
    )


def _clone(model, args: HoleArgs, steps: int, buffer) -> list[float]:
    return behaviour_clone(model, steps, args.batch_size, augment=not args.no_augment, seed=args.seed, buffer=buffer)


def _save(state, path, config, card) -> None:
    from agents.hole.networks import save_actor

    save_actor(state, path, config, card)


def _trained_by(args: HoleArgs) -> str:
    return (
        f"python -m agents.train hole --run-dir {args.run_dir} --seed {args.seed} "
        f"--total-steps {args.total_steps} --bc-demo-steps {args.bc_demo_steps} "
        f"--bc-steps {args.bc_steps} --image-size {args.image_size} --batch-size {args.batch_size}"
        f" --actor-freeze-steps {args.actor_freeze_steps} --bc-interleave {args.bc_interleave} --ent-coef {args.ent_coef}"
        + (" --no-augment" if args.no_augment else "")
    )


HOLE_TASK = SacTask(
    name="hole", title="dmsh-cad hole-decomposition agent (SAC, dual-view CNN)",
    make_env=make_env, validation=_validation, policy="CnnPolicy", policy_kwargs=_policy_kwargs,
    config_of=config_of, clone=_clone, save=_save, trained_by=_trained_by,
    progress=("holes_cut", _holes_cut),
)
"""The hole agent's side of :func:`agents.sac_runs.train_sac`."""


def train_hole(args: HoleArgs) -> Path:
    """One run (:func:`agents.sac_runs.train_sac` with :data:`HOLE_TASK`): ``RUN/hole.pt``."""
    return train_sac(args, HOLE_TASK)


def main(argv) -> int:
    train_hole(_parse(argv))
    return 0
