"""Train the block-decomposition agent: ``python -m agents.train block [--options]``.

Stable-Baselines3's ``SAC`` (paper section 4.2) on :class:`agents.envs.block_env.BlockEnv`, the
``MultiInputPolicy`` with :class:`agents.block.networks.BlockEncoder` as its features extractor
(actor and critic each with their own), automatic temperature, Polyak targets: the run loop of
:func:`agents.sac_runs.train_sac` (resumable, TensorBoard in ``RUN/tb``, validation in
``RUN/progress.csv``, the best actor as ``RUN/block.pt`` with its card). Domains are generated
afresh at every reset (:func:`agents.block.domains.concave_domain`); the validation seed
:data:`VALIDATION_SEED` and the held-out seed :data:`HELD_OUT_SEED` are never trained on.

Warm start, optional: ``--bc-demo-steps`` transitions of the geometric splitter (the
environment's expert, which replays ``dmsh_cad.decompose``'s splits exactly) and ``--bc-steps``
Adam steps of the actor's deterministic a0 towards the splitter's (mean squared error: the
steering has no wrap); ``--actor-freeze-steps`` then keeps the actor fixed while the critics
learn its values, and ``--bc-interleave K`` goes on cloning (K steps on the demonstrations after
every SAC update).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from agents.sac_runs import SacArgs, SacTask, train_sac

__all__ = ["BlockArgs", "BLOCK_TASK", "train_block", "behaviour_clone", "VALIDATION_SEED", "HELD_OUT_SEED"]

VALIDATION_SEED = 778
"""Generator seed of the validation domains (the checkpoint's pick; not the held-out set)."""
HELD_OUT_SEED = 2025
"""Generator seed of the held-out evaluation domains: never trained on."""


@dataclass
class BlockArgs(SacArgs):
    run_dir: str = "runs/block"
    vector_width: int = 64


def _parse(argv) -> BlockArgs:
    from agents.train import _parse as parse_options

    return parse_options(BlockArgs, argv, prog="python -m agents.train block", description=__doc__.split("\n")[0])


def config_of(args: BlockArgs):
    from agents.block.networks import BlockConfig

    return BlockConfig(
        image_size=args.image_size, channels=tuple(int(c) for c in args.channels.split(",")),
        vector_width=args.vector_width, features_dim=args.features_dim, net_arch=(256, 256),
    )


def make_env(args: BlockArgs, seed: int):
    from stable_baselines3.common.monitor import Monitor

    from agents.envs.block_env import BlockEnv

    env = Monitor(BlockEnv(image_size=args.image_size))
    env.reset(seed=seed)
    env.action_space.seed(seed)
    return env


def _validation(args: BlockArgs):
    from agents.block.domains import concave_domains
    from agents.envs.block_env import BlockEnv

    return BlockEnv(image_size=args.image_size), concave_domains(VALIDATION_SEED, args.eval_domains)


def _reflex_removed(domain, info) -> float:
    from agents.geometry.loops import interior_angles
    from dmsh_cad.decompose import REFLEX_ANGLE

    before = int((interior_angles(domain.points[domain.loops[0]]) > REFLEX_ANGLE).sum())
    return before - info["reflex_left"]


def behaviour_clone(model, steps: int, batch: int, buffer=None) -> list[float]:
    """``steps`` Adam steps of the actor's deterministic a0 towards the demonstrations' (MSE) in
    ``buffer`` (default the model's replay buffer)."""
    losses = []
    actor = model.actor
    buffer = model.replay_buffer if buffer is None else buffer
    for _ in range(steps):
        data = buffer.sample(batch)
        loss = ((actor(data.observations, deterministic=True) - data.actions) ** 2).mean()
        actor.optimizer.zero_grad()
        loss.backward()
        actor.optimizer.step()
        losses.append(float(loss.detach()))
    return losses


def _policy_kwargs(config) -> dict:
    from agents.block.networks import BlockEncoder

    return dict(
        features_extractor_class=BlockEncoder,
        features_extractor_kwargs=dict(features_dim=config.features_dim, channels=config.channels, vector_width=config.vector_width),
        net_arch=list(config.net_arch), share_features_extractor=False, normalize_images=False,
    )


def _save(state, path, config, card) -> None:
    from agents.block.networks import save_actor

    save_actor(state, path, config, card)


def _trained_by(args: BlockArgs) -> str:
    return (
        f"python -m agents.train block --run-dir {args.run_dir} --seed {args.seed} "
        f"--total-steps {args.total_steps} --bc-demo-steps {args.bc_demo_steps} --bc-steps {args.bc_steps} "
        f"--image-size {args.image_size} --batch-size {args.batch_size} "
        f"--actor-freeze-steps {args.actor_freeze_steps} --bc-interleave {args.bc_interleave} --ent-coef {args.ent_coef}"
    )


BLOCK_TASK = SacTask(
    name="block", title="dmsh-cad block-decomposition agent (SAC, dual-view CNN + vector MLP)",
    make_env=make_env, validation=_validation, policy="MultiInputPolicy", policy_kwargs=_policy_kwargs,
    config_of=config_of, clone=lambda model, args, steps, buffer: behaviour_clone(model, steps, args.batch_size, buffer),
    save=_save, trained_by=_trained_by, progress=("reflex_removed", _reflex_removed),
)
"""The block agent's side of :func:`agents.sac_runs.train_sac`."""


def train_block(args: BlockArgs) -> Path:
    """One run: ``RUN/block.pt`` (the best validated actor)."""
    return train_sac(args, BLOCK_TASK)


def main(argv) -> int:
    train_block(_parse(argv))
    return 0
