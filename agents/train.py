"""Train the agents.  ``python -m agents.train mesher|hole|block [--options]``

(The hole agent's training is :mod:`agents.hole.train`, the block agent's :mod:`agents.block.train`.)

The meshing agent (paper section 3.3), one readable loop in the CleanRL manner:

* optional warm start (beyond the paper, measured as an ablation): expert demonstrations go into
  the replay buffer and the actor is behaviour-cloned on them for ``bc_steps``;
* phase 1, pre-training on the unit square for ``phase1_steps`` environment steps (0 gives the
  paper's "baseline" without curriculum);
* phase 2, ensemble training with bagging: a pool of training domains (generated ones and the
  training half of the FreeMesh-RL domains), each scored by its net average reward per step; every
  ``bag_every`` episodes the next domain is drawn by a softmax over the negated scores (domains
  the agent does badly on come up more often; ``bag_sign=+1`` turns that round), and every
  ``refresh_every`` episodes the generated members of the pool are replaced by new ones;
  ``phase2_squares`` of the phase-2 episodes go back to phase 1's squares (rehearsal).

The exploration the temperatures keep is set by the target entropies: ``disc_prior`` (the type
choice's, that of a ``(p, 1 - p)`` draw) and ``cont_entropy_per_dim`` (SAC's ``-1`` per
parameter by default). ``snapshot_every`` keeps the actor every so many steps under
``run_dir/snapshots`` (to choose among them on validation domains afterwards).

Everything is seeded; TensorBoard logs and ``progress.csv`` go to ``run_dir``; a checkpoint
(networks, optimisers, temperatures, replay buffer, every random state, counters, pool) is
written at episode ends every ``ckpt_every`` steps and at the end, and ``--resume`` continues from
it exactly. ``max_wall`` stops a run cleanly (checkpoint written) so that it can span sessions.
The final actor is written to ``run_dir/mesher.pt`` (load it with
:meth:`agents.mesher.policy.MesherPolicy.load`).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import pickle
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class MesherArgs:
    run_dir: str = "runs/mesher"
    seed: int = 1
    total_steps: int = 300_000
    phase1_steps: int = 100_000
    learning_starts: int = 2_000
    batch_size: int = 256
    buffer_size: int = 400_000
    update_every: int = 2  # env steps per gradient step (update-to-data ratio 1/update_every)
    gamma: float = 0.99
    bag_every: int = 4
    refresh_every: int = 50
    pool_generated: int = 24
    bag_temperature: float = 0.25
    bag_sign: float = -1.0  # -1: domains with the lowest score drawn most often; +1: the highest
    phase2_squares: float = 0.0  # share of phase-2 episodes on phase 1's squares (rehearsal)
    disc_prior: float = 0.18  # the discrete target entropy: that of a (p, 1 - p) type choice
    cont_entropy_per_dim: float = -1.0  # the continuous target entropy per parameter
    area_weighted_reward: bool = False  # MeshEnv(area_weighted=True): an element's reward by its area
    snapshot_every: int = 0  # keep the actor every this many steps (run_dir/snapshots), 0: never
    bc_demo_steps: int = 0  # expert transitions for the warm start (0: no warm start)
    bc_steps: int = 0  # behaviour-cloning gradient steps on them
    max_episode_steps: int = 1500
    ckpt_every: int = 20_000
    log_every: int = 1_000
    eval_every: int = 25_000
    threads: int = 1
    max_wall: float = 0.0  # seconds; 0 = no limit
    resume: bool = False


def _parse(cls, argv, prog: str = "python -m agents.train mesher", description: str | None = None):
    """``cls`` (a dataclass of options) from ``argv``: one ``--kebab-case`` option per field,
    a flag for each bool."""
    p = argparse.ArgumentParser(prog=prog, description=description or __doc__.split("\n")[0])
    for f in dataclasses.fields(cls):
        name = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            p.add_argument(name, action="store_true", default=f.default)
        else:
            typ = {"int": int, "float": float, "str": str}[f.type if isinstance(f.type, str) else f.type.__name__]
            p.add_argument(name, type=typ, default=f.default)
    return cls(**vars(p.parse_args(argv)))


class Replay:
    """A circular buffer of hybrid-action transitions in numpy."""

    def __init__(self, size: int, obs_dim: int, n_types: int, param_dim: int):
        self.size, self.n, self.pos = size, 0, 0
        self.obs = np.zeros((size, obs_dim), np.float32)
        self.next_obs = np.zeros((size, obs_dim), np.float32)
        self.mask = np.zeros((size, n_types), bool)
        self.next_mask = np.zeros((size, n_types), bool)
        self.type = np.zeros(size, np.int64)
        self.param = np.zeros((size, param_dim), np.float32)
        self.reward = np.zeros(size, np.float32)
        self.done = np.zeros(size, np.float32)

    def add(self, obs, mask, k, z, r, obs2, mask2, done):
        i = self.pos
        self.obs[i], self.mask[i], self.type[i], self.param[i] = obs, mask, k, z
        self.reward[i], self.next_obs[i], self.next_mask[i], self.done[i] = r, obs2, mask2, done
        self.pos = (i + 1) % self.size
        self.n = min(self.n + 1, self.size)

    def sample(self, rng: np.random.Generator, batch: int):
        import torch

        idx = rng.integers(0, self.n, batch)
        return {
            "obs": torch.from_numpy(self.obs[idx]),
            "mask": torch.from_numpy(self.mask[idx]),
            "type": torch.from_numpy(self.type[idx]),
            "param": torch.from_numpy(self.param[idx]),
            "reward": torch.from_numpy(self.reward[idx]),
            "next_obs": torch.from_numpy(self.next_obs[idx]),
            "next_mask": torch.from_numpy(self.next_mask[idx]),
            "done": torch.from_numpy(self.done[idx]),
        }


class DomainPool:
    """Phase-2 bagging over training domains scored by their net average reward per step."""

    def __init__(self, rng, n_generated: int, temperature: float, sign: float = -1.0):
        from agents.mesher.domains import TRAIN_SHARED, generated_domain, shared_domains

        self.temperature = temperature
        self.sign = sign
        self.fixed = list(shared_domains(TRAIN_SHARED).values())
        self._gen = generated_domain
        self.generated = [generated_domain(rng) for _ in range(n_generated)]
        self.scores = np.zeros(len(self.fixed) + n_generated)
        self.current = 0

    @property
    def loops(self):
        return self.fixed + self.generated

    def draw(self, rng) -> None:
        s = self.sign * self.scores / self.temperature
        p = np.exp(s - s.max())
        self.current = int(rng.choice(len(p), p=p / p.sum()))

    def record(self, ret_per_step: float) -> None:
        i = self.current
        self.scores[i] = 0.7 * self.scores[i] + 0.3 * ret_per_step

    def refresh(self, rng) -> None:
        self.generated = [self._gen(rng) for _ in self.generated]
        self.scores[len(self.fixed):] = 0.0


def _square(rng) -> np.ndarray:
    from agents.mesher.domains import unit_square

    return unit_square(int(rng.integers(3, 11)))


def _validation(seed: int = 12345, n: int = 12):
    """Fixed generated domains for the learning curve (never the held-out ones)."""
    from agents.mesher.domains import generated_domain, unit_square

    rng = np.random.default_rng(seed)
    return [unit_square(6)] + [generated_domain(rng) for _ in range(n - 1)]


def evaluate_policy(policy, loops, max_steps: int = 1500) -> dict:
    """Deterministic episodes on ``loops``: completion rate and scaled Jacobian of the quads."""
    from agents.envs.mesh_env import MeshEnv
    from agents.geometry.quality import scaled_jacobian
    from agents.mesher.policy import run_batch

    envs = []
    for lp in loops:
        env = MeshEnv(max_steps=max_steps)
        env.reset(seed=0, options={"loops": [lp]})
        envs.append(env)
    res = run_batch(envs, policy)
    sj = []
    for env, r in zip(envs, res):
        if r["finished"]:
            P, Q = env.mesh()
            sj.append(scaled_jacobian(P, Q))
    allq = np.concatenate(sj) if sj else np.zeros(0)
    return {
        "finished": float(np.mean([r["finished"] for r in res])),
        "mean_sj": float(allq.mean()) if len(allq) else 0.0,
        "min_sj": float(allq.min()) if len(allq) else 0.0,
        "steps": float(np.mean([r["steps"] for r in res])),
    }


def collect_demos(env, replay: Replay, rng, n_steps: int, loops_fn) -> int:
    """Expert episodes into the replay buffer; returns the number of transitions."""
    from agents.mesher.expert import expert_action

    n = 0
    while n < n_steps:
        obs, info = env.reset(seed=int(rng.integers(2**31)), options={"loops": [loops_fn()]})
        mask = info["mask"]
        for _ in range(env.max_steps):
            k, z = expert_action(env)
            obs2, r, term, trunc, info2 = env.step((k, z))
            replay.add(obs, mask, k, z, r, obs2, info2["mask"], float(term))
            obs, mask = obs2, info2["mask"]
            n += 1
            if term or trunc or n >= n_steps:
                break
    return n


def train_mesher(args: MesherArgs) -> Path:
    import torch
    from torch.utils.tensorboard import SummaryWriter

    from agents.envs.mesh_env import MeshEnv
    from agents.envs.state import STATE_DIM
    from agents.mesher.policy import MesherPolicy
    from agents.mesher.psac import PSAC, PSACConfig, parameter_count

    torch.set_num_threads(args.threads)
    run = Path(args.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    ckpt_path = run / "checkpoint.pt"
    cfg = PSACConfig(obs_dim=STATE_DIM, gamma=args.gamma, disc_prior=args.disc_prior,
                     cont_entropy_per_dim=args.cont_entropy_per_dim)
    torch.manual_seed(args.seed)
    agent = PSAC(cfg)
    env = MeshEnv(max_steps=args.max_episode_steps, area_weighted=args.area_weighted_reward)
    replay = Replay(args.buffer_size, STATE_DIM, len(cfg.param_dims), max(cfg.param_dims))
    rng = np.random.default_rng(args.seed)
    env.reset(seed=args.seed)
    pool = DomainPool(rng, args.pool_generated, args.bag_temperature, args.bag_sign)
    state = {"step": 0, "episode": 0, "wall": 0.0, "bc_done": False, "best": None}
    if args.resume and ckpt_path.exists():
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)
        agent.load_state_dict(ck["agent"])
        with open(run / "replay.pkl", "rb") as fh:
            replay.__dict__.update(pickle.load(fh))
        rng.bit_generator.state = ck["rng"]
        torch.set_rng_state(ck["torch_rng"])
        env.np_random.bit_generator.state = ck["env_rng"]
        pool.generated = [np.asarray(g) for g in ck["pool"]["generated"]]
        pool.scores = np.asarray(ck["pool"]["scores"])
        pool.current = int(ck["pool"]["current"])
        state = ck["state"]
        print(f"resumed at step {state['step']}, episode {state['episode']}", flush=True)
    (run / "args.json").write_text(json.dumps(dataclasses.asdict(args), indent=2))
    writer = SummaryWriter(str(run / "tb"))
    log_fh = _progress_log(run / "progress.csv", args.resume)
    log = csv.writer(log_fh)
    print(f"P-SAC actor {parameter_count(agent.actor)} parameters, critics "
          f"{parameter_count(agent.critics)} (online), seed {args.seed}", flush=True)

    t_start = time.perf_counter() - state["wall"]

    # -- warm start: expert demonstrations and behaviour cloning ------------------------------
    if args.bc_demo_steps and not state["bc_done"]:
        def demo_loop():
            if rng.random() < 0.3:
                return _square(rng)
            return pool.loops[int(rng.integers(len(pool.loops)))]

        n = collect_demos(env, replay, rng, args.bc_demo_steps, demo_loop)
        losses = [agent.bc_update(replay.sample(rng, args.batch_size)) for _ in range(args.bc_steps)]
        print(f"warm start: {n} expert transitions, {args.bc_steps} BC steps, loss "
              f"{losses[0] if losses else 0:.3f} -> {losses[-1] if losses else 0:.3f}", flush=True)
        state["bc_done"] = True

    val_loops = _validation()
    last_metrics: dict = {}
    val = {"finished": "", "mean_sj": "", "min_sj": ""}
    stop = False
    while state["step"] < args.total_steps and not stop:
        # -- one episode -------------------------------------------------------------------
        phase = 1 if state["step"] < args.phase1_steps else 2
        rehearse = phase == 2 and args.phase2_squares > 0 and rng.random() < args.phase2_squares
        if phase == 1 or rehearse:
            loop, domain = _square(rng), -1
        else:
            if state["episode"] % args.bag_every == 0:
                pool.draw(rng)
            loop, domain = pool.loops[pool.current], pool.current
        obs, info = env.reset(options={"loops": [loop]})
        mask = info["mask"]
        ep_ret, ep_len = 0.0, 0
        while True:
            if replay.n < args.learning_starts and not state["bc_done"]:
                k = int(rng.choice(np.flatnonzero(mask))) if mask.any() else 1
                z = rng.uniform(-1, 1, 2).astype(np.float32)
            else:
                kk, zz = agent.act(obs[None], mask[None])
                k, z = int(kk[0]), zz[0]
            obs2, r, term, trunc, info2 = env.step((k, z))
            replay.add(obs, mask, k, z, r, obs2, info2["mask"], float(term))
            obs, mask = obs2, info2["mask"]
            ep_ret += r
            ep_len += 1
            state["step"] += 1
            if replay.n >= args.learning_starts and state["step"] % args.update_every == 0:
                last_metrics = agent.update(replay.sample(rng, args.batch_size))
            if state["step"] % args.log_every == 0 and last_metrics:
                for key, v in last_metrics.items():
                    writer.add_scalar(key, v, state["step"])
            if state["step"] % args.eval_every == 0:
                pol = MesherPolicy.from_actor_state(dataclasses.asdict(cfg), agent.actor.state_dict())
                val = evaluate_policy(pol, val_loops)
                for key, v in val.items():
                    writer.add_scalar("val/" + key, v, state["step"])
                print(f"step {state['step']}: validation {val}", flush=True)
            if term or trunc:
                break
        state["episode"] += 1
        if phase == 2 and domain >= 0:
            pool.record(ep_ret / max(ep_len, 1))
            if state["episode"] % args.refresh_every == 0:
                pool.refresh(rng)
        wall = time.perf_counter() - t_start
        writer.add_scalar("episode/return", ep_ret, state["step"])
        writer.add_scalar("episode/finished", float(info2.get("finished", False)), state["step"])
        writer.add_scalar("episode/quads", len(env.quads), state["step"])
        log.writerow([state["step"], state["episode"], f"{wall:.1f}", phase, domain, f"{ep_ret:.3f}",
                      int(bool(info2.get("finished"))), len(env.quads), val["finished"], val["mean_sj"],
                      val["min_sj"], f"{last_metrics.get('alpha/disc', 0):.4f}",
                      f"{last_metrics.get('alpha/cont', 0):.4f}", f"{last_metrics.get('loss/critic', 0):.4f}"])
        val = {"finished": "", "mean_sj": "", "min_sj": ""}
        out_of_time = args.max_wall and wall >= args.max_wall
        if _crossed(state["step"], ep_len, args.ckpt_every) or out_of_time:
            state["wall"] = wall
            _checkpoint(run, agent, replay, rng, env, pool, state)
            log_fh.flush()
        if args.snapshot_every and _crossed(state["step"], ep_len, args.snapshot_every):
            _save_actor(run / "snapshots" / f"actor_{state['step']:07d}.pt", agent, cfg, state["step"], args.seed)
        if out_of_time:
            print(f"max_wall reached at step {state['step']}; resume with --resume", flush=True)
            stop = True

    state["wall"] = time.perf_counter() - t_start
    _checkpoint(run, agent, replay, rng, env, pool, state)
    final = run / "mesher.pt"
    _save_actor(final, agent, cfg, state["step"], args.seed)
    (run / "summary.json").write_text(json.dumps({
        "steps": state["step"], "episodes": state["episode"], "wall_s": state["wall"],
        "updates": agent.updates, "actor_parameters": parameter_count(agent.actor),
        "critic_parameters_online": parameter_count(agent.critics), "args": dataclasses.asdict(args),
    }, indent=2))
    log_fh.close()
    writer.close()
    print(f"done: {state['step']} steps, {state['episode']} episodes, {state['wall']:.0f} s -> {final}", flush=True)
    return final


def _crossed(step: int, ep_len: int, every: int) -> bool:
    """Whether the episode of ``ep_len`` steps that ended at ``step`` passed a multiple of ``every``."""
    return step // every != (step - ep_len) // every


PROGRESS_COLUMNS = ["step", "episode", "wall_s", "phase", "domain", "ep_return", "ep_finished", "ep_quads",
                    "val_finished", "val_mean_sj", "val_min_sj", "alpha_disc", "alpha_cont", "critic_loss"]


def _progress_log(path: Path, resume: bool):
    """``progress.csv`` open for appending rows of :data:`PROGRESS_COLUMNS`: new unless resuming;
    a resumed run's file written with other columns (an older version) is rewritten with these
    first, its rows kept by column name."""
    if resume and path.exists():
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
            fh.seek(0)
            header = next(csv.reader(fh), [])
        if header == PROGRESS_COLUMNS:
            return open(path, "a", newline="")
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, PROGRESS_COLUMNS, restval="", extrasaction="ignore")
            w.writeheader()
            w.writerows(rows)
        os.replace(tmp, path)
        return open(path, "a", newline="")
    fh = open(path, "w", newline="")
    csv.writer(fh).writerow(PROGRESS_COLUMNS)
    return fh


def _save_actor(path: Path, agent, cfg, step: int, seed: int) -> None:
    """The actor alone, as :meth:`agents.mesher.policy.MesherPolicy.load` reads it."""
    import torch

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save({"config": dataclasses.asdict(cfg), "actor": agent.actor.state_dict(), "steps": step, "seed": seed}, tmp)
    os.replace(tmp, path)


def _checkpoint(run: Path, agent, replay, rng, env, pool, state) -> None:
    import torch

    tmp = run / "checkpoint.tmp"
    torch.save({"agent": agent.state_dict(), "rng": rng.bit_generator.state,
                "torch_rng": torch.get_rng_state(), "env_rng": env.np_random.bit_generator.state,
                "pool": {"generated": pool.generated, "scores": pool.scores, "current": pool.current},
                "state": dict(state)}, tmp)
    with open(run / "replay.tmp", "wb") as fh:
        pickle.dump(replay.__dict__, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(run / "replay.tmp", run / "replay.pkl")
    os.replace(tmp, run / "checkpoint.pt")


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("mesher", "hole", "block"):
        print("usage: python -m agents.train mesher|hole|block [--options]  (see --help)", file=sys.stderr)
        return 2
    if argv[0] == "block":
        from agents.block.train import main as block_main

        return block_main(argv[1:])
    if argv[0] == "hole":
        from agents.hole.train import main as hole_main

        return hole_main(argv[1:])
    args = _parse(MesherArgs, argv[1:])
    train_mesher(args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
