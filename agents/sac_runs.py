"""One training run of a decomposition agent with Stable-Baselines3's ``SAC``, for any task.

The hole agent (:mod:`agents.hole.train`) and the block agent (:mod:`agents.block.train`) train
the same way and differ only in their environment, networks and cloning loss, which a
:class:`SacTask` gives: an optional warm start by behaviour cloning from the environment's
``expert_action()`` (``bc_demo_steps`` expert transitions into the replay buffer, then
``bc_steps`` gradient steps of the task's cloning loss; ``learning_starts`` is then 0), an
optional critic warm-up (``actor_freeze_steps``: the actor fixed for the first SAC updates), an
optional cloning term kept on (``bc_interleave``: that many cloning steps on the demonstrations,
kept apart from the replay buffer, after each SAC update once the actor may move),
periodic validation of the deterministic policy on fixed domains (``RUN/progress.csv``,
TensorBoard scalars, the best actor kept as ``RUN/<name>.pt`` with its card), and checkpoints
(the model with its optimisers and temperature, the replay buffer, the counters and the wall
time spent) every ``ckpt_every`` steps and at ``max_wall`` seconds, which ``resume`` continues
from (the random streams re-seeded from the step count: a resumed run is not bit-identical to an
uninterrupted one).

The options are a :class:`SacArgs` (each agent's subclass adds its own).
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import json
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["SacArgs", "SacTask", "play", "collect_demos", "train_sac"]


@dataclass
class SacArgs:
    """The options every agent's run takes (``python -m agents.train hole|block --help``)."""

    run_dir: str = "runs/agent"
    seed: int = 1
    total_steps: int = 40_000
    image_size: int = 48
    channels: str = "16,32,32"
    features_dim: int = 256
    batch_size: int = 64
    buffer_size: int = 50_000
    learning_starts: int = 1_000
    gamma: float = 0.95
    tau: float = 0.005
    lr: float = 3e-4
    bc_demo_steps: int = 0
    bc_steps: int = 0
    actor_freeze_steps: int = 0  # SAC steps with the actor frozen (the critics learn the cloned policy first)
    bc_interleave: int = 0  # cloning steps on the demonstrations after each SAC update (keeps the actor near them)
    ent_coef: str = "auto"  # SB3's ent_coef: "auto", "auto_<initial>" or a fixed float
    ckpt_every: int = 5_000
    eval_every: int = 2_500
    eval_domains: int = 24
    threads: int = 1
    max_wall: float = 0.0
    resume: bool = False


@dataclass(frozen=True)
class SacTask:
    """What one agent's training needs beside the generic loop.

    Attributes:
        name: the actor's file stem (``RUN/<name>.pt``) and the agent's name on its card.
        title: the card's ``name``.
        make_env: ``(args, seed) -> env`` (a Monitor-wrapped env with ``expert_action()``).
        validation: ``args -> (env, domains)``: the fixed validation episodes.
        policy: SB3's policy name (``"CnnPolicy"``, ``"MultiInputPolicy"``).
        policy_kwargs: ``config -> dict`` for SB3's ``policy_kwargs``.
        config_of: ``args -> config`` (a dataclass, saved on the card).
        clone: ``(model, args, steps, buffer) -> losses``: ``steps`` behaviour-cloning steps on
            ``buffer`` (a replay buffer of demonstrations).
        save: ``(actor_state_dict, path, config, card) -> None``.
        trained_by: ``args -> str``, the command that makes the run.
        progress: ``(key, (domain, last info) -> float)``: the task's own validation figure.
    """

    name: str
    title: str
    make_env: Callable
    validation: Callable
    policy: str
    policy_kwargs: Callable
    config_of: Callable
    clone: Callable
    save: Callable
    trained_by: Callable
    progress: tuple[str, Callable]


def play(env, act, domains, progress: tuple[str, Callable] | None = None) -> dict:
    """Episodes of ``act(obs, env) -> action`` on ``domains``: mean return, success share, the
    task's ``progress`` figure per domain, steps."""
    rets, wins, prog, steps = [], [], [], []
    for d in domains:
        obs, info = env.reset(options={"domain": d})
        ret, done, n = 0.0, False, 0
        while not done:
            obs, r, term, trunc, info = env.step(act(obs, env))
            ret, n, done = ret + r, n + 1, term or trunc
        rets.append(ret)
        wins.append(info["success"])
        if progress is not None:
            prog.append(progress[1](d, info))
        steps.append(n)
    out = {"return": float(np.mean(rets)), "success": float(np.mean(wins))}
    if progress is not None:
        out[progress[0]] = float(np.mean(prog))
    out["episode_steps"] = float(np.mean(steps))
    return out


def _batch(obs):
    return {k: v[None] for k, v in obs.items()} if isinstance(obs, dict) else obs[None]


def collect_demos(model, env, n_steps: int) -> int:
    """Play the environment's expert for ``n_steps`` steps into the model's replay buffer."""
    obs, _ = env.reset()
    for _ in range(n_steps):
        a = env.unwrapped.expert_action()
        nxt, r, term, trunc, info = env.step(a)
        model.replay_buffer.add(_batch(obs), _batch(nxt), a[None], np.array([r]), np.array([term]),
                                [dict(info, **{"TimeLimit.truncated": trunc})])
        obs = nxt
        if term or trunc:
            obs, _ = env.reset()
    return n_steps


def train_sac(args, task: SacTask) -> Path:
    """One run (see the module); returns the path of the best actor, ``RUN/<name>.pt``."""
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(args.threads)
    run = Path(args.run_dir)
    ckpt = run / "checkpoint"
    meta_path = ckpt / "meta.json"
    config = task.config_of(args)
    resumed = args.resume and meta_path.exists()
    meta = json.loads(meta_path.read_text()) if resumed else {"wall_s": 0.0, "best_return": -1e9, "bc": None}
    set_random_seed(args.seed + (meta.get("steps", 0) if resumed else 0))
    env = task.make_env(args, args.seed + (meta.get("steps", 0) if resumed else 0))
    run.mkdir(parents=True, exist_ok=True)
    demos = None
    if resumed:
        model = SAC.load(ckpt / "model.zip", env=env, device="cpu", tensorboard_log=str(run / "tb"))
        model.load_replay_buffer(ckpt / "replay.pkl")
        if (ckpt / "demos.pkl").exists():
            with open(ckpt / "demos.pkl", "rb") as fh:
                demos = pickle.load(fh)
    else:
        model = SAC(
            task.policy, env, learning_rate=args.lr, buffer_size=args.buffer_size,
            learning_starts=0 if args.bc_steps else args.learning_starts, batch_size=args.batch_size,
            tau=args.tau, gamma=args.gamma, train_freq=1, gradient_steps=1,
            ent_coef=args.ent_coef if args.ent_coef.startswith("auto") else float(args.ent_coef),
            policy_kwargs=task.policy_kwargs(config),
            tensorboard_log=str(run / "tb"), seed=args.seed, device="cpu", verbose=0,
        )
        if args.bc_demo_steps:
            t = time.perf_counter()
            collect_demos(model, env, args.bc_demo_steps)
            if args.bc_interleave:
                demos = copy.deepcopy(model.replay_buffer)
            losses = task.clone(model, args, args.bc_steps, model.replay_buffer) if args.bc_steps else []
            meta["bc"] = {"demo_steps": args.bc_demo_steps, "bc_steps": args.bc_steps,
                          "final_loss": float(np.mean(losses[-50:])) if losses else None,
                          "seconds": time.perf_counter() - t}
            print(f"behaviour cloning: {meta['bc']}", flush=True)
    val_env, val_domains = task.validation(args)
    progress = run / "progress.csv"
    best_path = run / f"{task.name}.pt"
    t0 = time.perf_counter()
    wall0 = meta["wall_s"]

    def act_det(obs, _env):
        a, _ = model.predict(obs, deterministic=True)
        return a

    def validate() -> dict:
        return play(val_env, act_det, val_domains, task.progress)

    def checkpoint():
        ckpt.mkdir(parents=True, exist_ok=True)
        model.save(ckpt / "model.tmp.zip")
        (ckpt / "model.tmp.zip").replace(ckpt / "model.zip")
        model.save_replay_buffer(ckpt / "replay.tmp.pkl")
        (ckpt / "replay.tmp.pkl").replace(ckpt / "replay.pkl")
        if demos is not None and not (ckpt / "demos.pkl").exists():  # written once: they do not change
            with open(ckpt / "demos.tmp.pkl", "wb") as fh:
                pickle.dump(demos, fh, protocol=pickle.HIGHEST_PROTOCOL)
            (ckpt / "demos.tmp.pkl").replace(ckpt / "demos.pkl")
        meta.update(steps=int(model.num_timesteps), wall_s=wall0 + time.perf_counter() - t0)
        (ckpt / "meta.json.tmp").write_text(json.dumps(meta, indent=2))
        (ckpt / "meta.json.tmp").replace(meta_path)

    def card(score: dict) -> dict:
        return {
            "name": task.title,
            "trained_by": task.trained_by(args),
            "steps": int(model.num_timesteps), "seed": args.seed,
            "wall_s": wall0 + time.perf_counter() - t0,
            "machine": f"CPU, {args.threads} training thread(s), no GPU",
            "actor_parameters": sum(p.numel() for p in model.actor.parameters()),
            "critic_parameters": sum(p.numel() for p in model.critic.parameters()),
            "args": dataclasses.asdict(args), "behaviour_cloning": meta.get("bc"),
            "validation": score,
        }

    if meta.get("bc") and "validation" not in meta["bc"]:  # the cloned policy, before SAC
        meta["bc"]["validation"] = validate()
        print(f"after behaviour cloning: validation {meta['bc']['validation']}", flush=True)
        if meta["bc"]["validation"]["return"] > meta["best_return"]:
            meta["best_return"] = meta["bc"]["validation"]["return"]
            task.save(model.actor.state_dict(), best_path, config, card(meta["bc"]["validation"]))

    def freeze_actor(frozen: bool) -> None:
        for p in model.actor.parameters():
            p.requires_grad_(not frozen)

    thaw_at = model.num_timesteps + args.actor_freeze_steps if args.actor_freeze_steps else None
    if thaw_at is not None:
        freeze_actor(True)
        print(f"actor frozen until step {thaw_at}", flush=True)

    class Hooks(BaseCallback):
        def _on_step(self) -> bool:
            n = self.model.num_timesteps
            if thaw_at is not None and n == thaw_at + 1:  # step n's update comes after this call
                freeze_actor(False)
                print(f"actor thawed at step {n}", flush=True)
            if demos is not None and (thaw_at is None or n > thaw_at + 1):
                losses = task.clone(self.model, args, args.bc_interleave, demos)
                self.logger.record("train/bc_loss", float(np.mean(losses)))
            if n % args.eval_every == 0:
                score = validate()
                for k, v in score.items():
                    self.logger.record(f"validation/{k}", v)
                new = not progress.exists()
                with open(progress, "a", newline="") as fh:
                    w = csv.writer(fh)
                    if new:
                        w.writerow(["steps", "wall_s", *score])
                    w.writerow([n, round(wall0 + time.perf_counter() - t0, 1), *(round(v, 4) for v in score.values())])
                print(f"{n} steps {wall0 + time.perf_counter() - t0:.0f} s validation {score}", flush=True)
                if score["return"] > meta["best_return"]:
                    meta["best_return"] = score["return"]
                    task.save(self.model.actor.state_dict(), best_path, config, card(score))
            if n % args.ckpt_every == 0:
                checkpoint()
            if args.max_wall and wall0 + time.perf_counter() - t0 > args.max_wall:
                print(f"max wall time reached at {n} steps", flush=True)
                return False
            return True

    left = args.total_steps - model.num_timesteps
    if left > 0:
        model.learn(total_timesteps=left, callback=Hooks(), reset_num_timesteps=not resumed,
                    tb_log_name="sac", log_interval=10)
    checkpoint()
    task.save(model.actor.state_dict(), run / "last.pt", config, card(validate()))
    return best_path
