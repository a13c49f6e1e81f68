"""The hole agent's networks (paper section 5.2): a dual-stream CNN encoder of the two views and
the SAC actor on top of it, usable without Stable-Baselines3 at inference.

The encoder: one 3-layer CNN per view (3x3 kernels, stride 2, padding 1, each convolution
followed by a LayerNorm over its channels and pixels and a ReLU), the two flattened maps fused by
one dense layer with a LayerNorm and a ReLU. No vector input. Training (:mod:`agents.hole.train`)
gives SB3's ``SAC`` this class as its features extractor with ``share_features_extractor=False``,
so the actor and the critic have encoder instances of their own, as in the paper (SB3's twin Q
networks share the critic's one).

:class:`HoleActor` is SB3's SAC actor with the same module names (``features_extractor``,
``latent_pi``, ``mu``, ``log_std``), so its ``state_dict`` loads straight into it; it gives the
deterministic action ``tanh(mu)`` and samples of the squashed Gaussian.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

try:  # the features extractor is an SB3 class when SB3 is there (training), a module otherwise
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor as _Base
except ImportError:  # pragma: no cover - inference without SB3
    _Base = None

__all__ = ["HoleConfig", "DualViewEncoder", "SacActor", "HoleActor", "HolePolicy"]


@dataclass(frozen=True)
class HoleConfig:
    image_size: int = 64
    channels: tuple[int, int, int] = (16, 32, 32)
    features_dim: int = 256
    net_arch: tuple[int, ...] = (256, 256)
    extra: dict = field(default_factory=dict)


def _stream(image_size: int, channels) -> tuple[nn.Sequential, int]:
    layers, c_in, s = [], 1, image_size
    for c in channels:
        s = (s + 2 - 3) // 2 + 1
        layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.LayerNorm([c, s, s]), nn.ReLU()]
        c_in = c
    layers.append(nn.Flatten())
    return nn.Sequential(*layers), c_in * s * s


class _Encoder(nn.Module):
    def __init__(self, image_size: int, channels, features_dim: int):
        super().__init__()
        self.global_view, n = _stream(image_size, channels)
        self.local_view, _ = _stream(image_size, channels)
        self.fuse = nn.Sequential(nn.Linear(2 * n, features_dim), nn.LayerNorm(features_dim), nn.ReLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        obs = obs.float()  # masks of 0 and 1: no scaling
        g = self.global_view(obs[:, 0:1])
        lo = self.local_view(obs[:, 1:2])
        return self.fuse(torch.cat([g, lo], dim=1))


if _Base is not None:

    class DualViewEncoder(_Base):
        """SB3 features extractor: the two views of ``observation_space`` (2, S, S)."""

        def __init__(self, observation_space, features_dim: int = 256, channels=(16, 32, 32)):
            super().__init__(observation_space, features_dim)
            self.encoder = _Encoder(observation_space.shape[-1], channels, features_dim)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.encoder(obs)

else:  # pragma: no cover

    class DualViewEncoder(nn.Module):
        def __init__(self, observation_space, features_dim: int = 256, channels=(16, 32, 32)):
            super().__init__()
            self.features_dim = features_dim
            self.encoder = _Encoder(observation_space.shape[-1], channels, features_dim)

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.encoder(obs)


class _Space:
    def __init__(self, image_size: int):
        self.shape = (2, image_size, image_size)


class SacActor(nn.Module):
    """SB3's SAC actor, rebuilt on a features extractor: encoder -> MLP -> (mu, log_std) -> tanh
    (SB3's module names, so its ``state_dict`` loads straight in)."""

    LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0

    def __init__(self, features_extractor: nn.Module, features_dim: int, net_arch, n_actions: int):
        super().__init__()
        self.features_extractor = features_extractor
        layers, n = [], features_dim
        for width in net_arch:
            layers += [nn.Linear(n, width), nn.ReLU()]
            n = width
        self.latent_pi = nn.Sequential(*layers)
        self.mu = nn.Linear(n, n_actions)
        self.log_std = nn.Linear(n, n_actions)

    def forward(self, obs, deterministic: bool = True, generator=None) -> torch.Tensor:
        z = self.latent_pi(self.features_extractor(obs))
        mu = self.mu(z)
        if deterministic:
            return torch.tanh(mu)
        std = torch.clamp(self.log_std(z), self.LOG_STD_MIN, self.LOG_STD_MAX).exp()
        eps = torch.randn(mu.shape, generator=generator)
        return torch.tanh(mu + std * eps)


class HoleActor(SacActor):
    """The hole agent's actor: the dual-view encoder, two ray angles."""

    def __init__(self, config: HoleConfig):
        encoder = DualViewEncoder(_Space(config.image_size), config.features_dim, config.channels)
        super().__init__(encoder, config.features_dim, config.net_arch, 2)
        self.config = config


class HolePolicy:
    """The shipped hole agent: ``act(obs)`` -> action in [-1, 1]^2 (the env's action space).

    ``HolePolicy.load(path)`` reads ``path`` (the actor's weights) and the JSON beside it
    (``hole.pt`` -> ``hole.json``, its ``config``)."""

    def __init__(self, actor: HoleActor, seed: int = 0):
        self.actor = actor.eval()
        self.generator = torch.Generator().manual_seed(seed)

    @classmethod
    def load(cls, path: str | Path, seed: int = 0) -> HolePolicy:
        path = Path(path)
        card = json.loads(path.with_suffix(".json").read_text())
        cfg = card["config"]
        config = HoleConfig(
            image_size=cfg["image_size"], channels=tuple(cfg["channels"]),
            features_dim=cfg["features_dim"], net_arch=tuple(cfg["net_arch"]),
        )
        actor = HoleActor(config)
        actor.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        return cls(actor, seed)

    @torch.no_grad()
    def act(self, obs: np.ndarray, deterministic: bool = True, n: int = 1) -> np.ndarray:
        """One action ``(2,)`` for one observation ``(2, S, S)``; with ``n > 1`` (sampling only)
        ``n`` actions ``(n, 2)``."""
        x = torch.as_tensor(np.asarray(obs)[None]).expand(n, *obs.shape)
        a = self.actor(x, deterministic=deterministic, generator=self.generator).numpy()
        return a[0] if n == 1 else a


def save_actor(actor_state: dict, path: str | Path, config: HoleConfig, card: dict) -> None:
    """Write the actor's weights to ``path`` and its card (with ``config``) beside it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".pt.tmp")
    torch.save(actor_state, tmp)
    tmp.replace(path)
    card = dict(card, config=asdict(config))
    tmpj = path.with_suffix(".json.tmp")
    tmpj.write_text(json.dumps(card, indent=2, default=float) + "\n")
    tmpj.replace(path.with_suffix(".json"))
