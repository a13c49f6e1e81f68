"""Parametric Soft Actor-Critic (paper section 3.2) for hybrid actions ``(k, z_k)``.

An action is a type ``k`` out of ``K`` and, for a parametric type, continuous parameters
``z_k`` in ``[-1, 1]^d_k``. The pieces, as the paper specifies them:

* :class:`Actor` -- one shared trunk, a discrete head of ``K`` logits (masked by the
  environment's validity mask) and, per parametric type, a head giving the mean and log-std of a
  tanh-squashed Gaussian;
* one critic *per type*: ``Q_k(s)`` for a type without parameters, ``Q_k(s, z_k)`` otherwise,
  each a twin with Polyak-averaged target copies (for the mesher's two types: four online and
  four target networks);
* the masked critic loss (a transition updates only the critic of the type it took) with a
  target that aggregates the types by ``pi(k | s')``;
* two temperatures, ``alpha_disc`` and ``alpha_cont``, tuned independently; the discrete target
  entropy is the Shannon entropy of a skewed prior (0.18 / 0.82 for the mesher), the continuous
  one ``-dim``.

A third action type is one more entry of ``param_dims``: one more logit, one more critic.

The temperature losses are the standard SAC ones, ``alpha (H - H_target)`` for both: the sign
printed for ``J(alpha_disc)`` in the paper would drive the temperature the wrong way.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

__all__ = ["PSACConfig", "Actor", "Critic", "PSAC", "binary_entropy"]

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def binary_entropy(p: float) -> float:
    """Shannon entropy (nats) of a two-outcome distribution ``(p, 1 - p)``."""
    return float(-(p * math.log(p) + (1 - p) * math.log(1 - p)))


@dataclass
class PSACConfig:
    obs_dim: int = 19
    param_dims: tuple[int, ...] = (0, 2)  # stitching has no parameters, creation has two
    actor_hidden: tuple[int, ...] = (256, 256, 128)
    critic_hidden: tuple[int, ...] = (256, 256)
    gamma: float = 0.99
    tau: float = 0.005
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    alpha_lr: float = 3e-4
    disc_prior: float = 0.18  # expected share of the rarer type (stitching) -> target entropy
    init_alpha: float = 0.2
    cont_entropy_per_dim: float = -1.0  # continuous target entropy per parameter (-1: SAC's -dim)

    @property
    def target_entropy_disc(self) -> float:
        if len(self.param_dims) == 2:
            return binary_entropy(self.disc_prior)
        # K types: the rarer ones share disc_prior, the most frequent takes the rest
        k = len(self.param_dims)
        p = np.full(k, self.disc_prior / (k - 1))
        p[-1] = 1 - self.disc_prior
        return float(-(p * np.log(p)).sum())

    @property
    def target_entropy_cont(self) -> float:
        return self.cont_entropy_per_dim * float(max(self.param_dims))


def _mlp(sizes, out: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    layers.append(nn.Linear(sizes[-1], out))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Shared trunk, ``K`` type logits and a (mean, log-std) head per parametric type."""

    def __init__(self, cfg: PSACConfig):
        super().__init__()
        self.param_dims = tuple(cfg.param_dims)
        sizes = (cfg.obs_dim, *cfg.actor_hidden)
        layers: list[nn.Module] = []
        for a, b in zip(sizes[:-1], sizes[1:]):
            layers += [nn.Linear(a, b), nn.ReLU()]
        self.trunk = nn.Sequential(*layers)
        h = sizes[-1]
        self.logits = nn.Linear(h, len(self.param_dims))
        self.heads = nn.ModuleDict(
            {str(k): nn.Linear(h, 2 * d) for k, d in enumerate(self.param_dims) if d > 0}
        )

    def forward(self, obs: torch.Tensor, mask: torch.Tensor | None = None):
        """``(logits, {k: (mean, log_std)})``; masked types get a logit of -1e9."""
        x = self.trunk(obs)
        logits = self.logits(x)
        if mask is not None:
            logits = logits.masked_fill(~mask, -1e9)
        params = {}
        for k, head in self.heads.items():
            mean, log_std = head(x).chunk(2, dim=-1)
            params[int(k)] = (mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX))
        return logits, params

    @staticmethod
    def squash(mean, log_std, deterministic: bool = False):
        """A tanh-squashed Gaussian sample (reparameterised) and its log-density."""
        if deterministic:
            u = mean
        else:
            u = mean + log_std.exp() * torch.randn_like(mean)
        z = torch.tanh(u)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)
        return z, logp


class Critic(nn.Module):
    """A twin ``Q_k``: two networks of ``(s)`` or ``(s, z_k)``."""

    def __init__(self, cfg: PSACConfig, param_dim: int):
        super().__init__()
        self.param_dim = param_dim
        sizes = (cfg.obs_dim + param_dim, *cfg.critic_hidden)
        self.q1 = _mlp(sizes, 1)
        self.q2 = _mlp(sizes, 1)

    def forward(self, obs, z=None):
        x = obs if self.param_dim == 0 else torch.cat([obs, z], dim=-1)
        return self.q1(x).squeeze(-1), self.q2(x).squeeze(-1)


def _fix_mask(mask: torch.Tensor) -> torch.Tensor:
    """Rows with no valid type (terminal states) get every type, so softmax stays finite."""
    empty = ~mask.any(dim=-1, keepdim=True)
    return mask | empty


class PSAC:
    """The learner: actor, per-type twin critics with targets, two temperatures."""

    def __init__(self, cfg: PSACConfig, device: str = "cpu"):
        self.cfg = cfg
        self.device = torch.device(device)
        self.actor = Actor(cfg).to(self.device)
        self.critics = nn.ModuleList([Critic(cfg, d) for d in cfg.param_dims]).to(self.device)
        self.targets = copy.deepcopy(self.critics)
        for p in self.targets.parameters():
            p.requires_grad_(False)
        self.log_alpha_disc = torch.tensor(math.log(cfg.init_alpha), requires_grad=True, device=self.device)
        self.log_alpha_cont = torch.tensor(math.log(cfg.init_alpha), requires_grad=True, device=self.device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.critic_lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha_disc, self.log_alpha_cont], lr=cfg.alpha_lr)
        self.updates = 0

    # -- acting ----------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: np.ndarray, mask: np.ndarray, deterministic: bool = False):
        """Batched actions: ``(types (B,), params (B, max_dim))`` for ``obs (B, D)``."""
        o = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        m = _fix_mask(torch.as_tensor(np.asarray(mask, dtype=bool), device=self.device))
        logits, params = self.actor(o, m)
        if deterministic:
            k = logits.argmax(-1)
        else:
            k = torch.distributions.Categorical(logits=logits).sample()
        z = torch.zeros(len(o), max(self.cfg.param_dims), device=self.device)
        for t, (mean, log_std) in params.items():
            zt, _ = Actor.squash(mean, log_std, deterministic)
            sel = k == t
            z[sel, : zt.shape[-1]] = zt[sel]
        return k.cpu().numpy(), z.cpu().numpy()

    # -- learning --------------------------------------------------------------------------
    def _policy_terms(self, obs, mask):
        """Per-type probabilities, log-probabilities, sampled parameters and their log-density."""
        logits, params = self.actor(obs, mask)
        logp_k = F.log_softmax(logits, dim=-1)
        p_k = logp_k.exp()
        z, logp_z = {}, {}
        for t, (mean, log_std) in params.items():
            z[t], logp_z[t] = Actor.squash(mean, log_std)
        return p_k, logp_k, z, logp_z

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, float]:
        """One gradient step of critics, actor and temperatures on a batch of transitions."""
        cfg = self.cfg
        obs, k, zb, r = batch["obs"], batch["type"], batch["param"], batch["reward"]
        obs2, done = batch["next_obs"], batch["done"]
        mask, mask2 = _fix_mask(batch["mask"]), _fix_mask(batch["next_mask"])
        a_disc, a_cont = self.log_alpha_disc.exp().detach(), self.log_alpha_cont.exp().detach()

        with torch.no_grad():
            p2, logp2, z2, logpz2 = self._policy_terms(obs2, mask2)
            v = torch.zeros_like(r)
            for t, tgt in enumerate(self.targets):
                if cfg.param_dims[t] == 0:
                    q1, q2 = tgt(obs2)
                    soft = torch.min(q1, q2)
                else:
                    q1, q2 = tgt(obs2, z2[t])
                    soft = torch.min(q1, q2) - a_cont * logpz2[t]
                v = v + p2[:, t] * (soft - a_disc * logp2[:, t])
            y = r + cfg.gamma * (1.0 - done) * v

        critic_loss = torch.zeros((), device=self.device)
        for t, critic in enumerate(self.critics):
            m = (k == t).float()
            if m.sum() == 0:
                continue
            d = cfg.param_dims[t]
            q1, q2 = critic(obs) if d == 0 else critic(obs, zb[:, :d])
            critic_loss = critic_loss + ((m * ((q1 - y) ** 2 + (q2 - y) ** 2)).sum() / m.sum())
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        # actor: E_s sum_k pi(k|s) (alpha_d log pi(k|s) + alpha_c log pi(z_k|s) - Q_k(s, z_k))
        for p in self.critics.parameters():
            p.requires_grad_(False)
        p_k, logp_k, z, logp_z = self._policy_terms(obs, mask)
        obj = torch.zeros_like(r)
        for t, critic in enumerate(self.critics):
            if cfg.param_dims[t] == 0:
                q = torch.min(*critic(obs))
                term = a_disc * logp_k[:, t] - q
            else:
                q = torch.min(*critic(obs, z[t]))
                term = a_disc * logp_k[:, t] + a_cont * logp_z[t] - q
            obj = obj + p_k[:, t] * term
        actor_loss = obj.mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        for p in self.critics.parameters():
            p.requires_grad_(True)

        # temperatures: the discrete one only where more than one type was allowed
        with torch.no_grad():
            ent_disc = -(p_k * logp_k).sum(-1)
            choice = (mask.sum(-1) > 1).float()
            cont_rows = torch.stack([mask[:, t] for t, d in enumerate(cfg.param_dims) if d > 0], -1).any(-1).float()
            ent_cont = -torch.stack([logp_z[t] for t in z], -1).mean(-1)
        loss_ad = self.log_alpha_disc * ((ent_disc - cfg.target_entropy_disc) * choice).sum() / choice.sum().clamp(min=1)
        loss_ac = self.log_alpha_cont * ((ent_cont - cfg.target_entropy_cont) * cont_rows).sum() / cont_rows.sum().clamp(min=1)
        self.alpha_opt.zero_grad(set_to_none=True)
        (loss_ad + loss_ac).backward()
        self.alpha_opt.step()

        with torch.no_grad():
            for p, pt in zip(self.critics.parameters(), self.targets.parameters()):
                pt.mul_(1 - cfg.tau).add_(p, alpha=cfg.tau)
        self.updates += 1
        return {
            "loss/critic": float(critic_loss.detach()),
            "loss/actor": float(actor_loss.detach()),
            "alpha/disc": float(a_disc),
            "alpha/cont": float(a_cont),
            "entropy/disc": float((ent_disc * choice).sum() / choice.sum().clamp(min=1)),
            "entropy/cont": float(ent_cont.mean()),
            "q/target_mean": float(y.mean()),
        }

    def bc_update(self, batch: dict[str, torch.Tensor]) -> float:
        """One behaviour-cloning step of the actor: cross-entropy on the type, Gaussian
        log-likelihood of the parameters where the demonstrated type has them."""
        mask = _fix_mask(batch["mask"])
        logits, params = self.actor(batch["obs"], mask)
        loss = F.cross_entropy(logits, batch["type"])
        for t, (mean, log_std) in params.items():
            sel = batch["type"] == t
            if sel.any():
                d = self.cfg.param_dims[t]
                u = torch.atanh(batch["param"][sel, :d].clamp(-0.995, 0.995))
                nll = 0.5 * ((u - mean[sel]) / log_std[sel].exp()) ** 2 + log_std[sel]
                loss = loss + nll.sum(-1).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.actor_opt.step()
        return float(loss.detach())

    # -- persistence -----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "config": asdict(self.cfg),
            "actor": self.actor.state_dict(),
            "critics": self.critics.state_dict(),
            "targets": self.targets.state_dict(),
            "log_alpha_disc": self.log_alpha_disc.detach().clone(),
            "log_alpha_cont": self.log_alpha_cont.detach().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "alpha_opt": self.alpha_opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, sd: dict) -> None:
        self.actor.load_state_dict(sd["actor"])
        self.critics.load_state_dict(sd["critics"])
        self.targets.load_state_dict(sd["targets"])
        with torch.no_grad():
            self.log_alpha_disc.copy_(sd["log_alpha_disc"])
            self.log_alpha_cont.copy_(sd["log_alpha_cont"])
        self.actor_opt.load_state_dict(sd["actor_opt"])
        self.critic_opt.load_state_dict(sd["critic_opt"])
        self.alpha_opt.load_state_dict(sd["alpha_opt"])
        self.updates = int(sd["updates"])

    @staticmethod
    def config_from(sd: dict) -> PSACConfig:
        c = dict(sd["config"])
        for key in ("param_dims", "actor_hidden", "critic_hidden"):
            c[key] = tuple(c[key])
        return PSACConfig(**c)


def parameter_count(module: nn.Module) -> int:
    return int(sum(p.numel() for p in module.parameters()))
