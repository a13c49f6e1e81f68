"""The block agent's networks (paper section 4.2): the pseudo-siamese dual CNN encoder of the two
grayscale views (the hole agent's: two distinct 3-layer CNNs, 3x3 kernels, stride 2, LayerNorm,
fused by a dense layer; :mod:`agents.hole.networks`), a vector MLP for the meshing agent's
state, and a fusion layer. SB3's ``SAC`` gets :class:`BlockEncoder` as the features extractor of
its ``MultiInputPolicy`` with ``share_features_extractor=False``: the actor and the critic have
their own encoder instances, as in the paper. :class:`BlockActor` rebuilds SB3's actor for
inference without SB3 (same module names, so its ``state_dict`` loads straight in).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from agents.envs.block_env import VECTOR_DIM
from agents.hole.networks import SacActor, _Base, _Encoder, save_actor

__all__ = ["BlockConfig", "BlockEncoder", "BlockActor", "BlockPolicy", "save_actor"]


@dataclass(frozen=True)
class BlockConfig:
    image_size: int = 48
    channels: tuple[int, int, int] = (16, 32, 32)
    vector_width: int = 64
    features_dim: int = 256
    net_arch: tuple[int, ...] = (256, 256)
    extra: dict = field(default_factory=dict)


class _Fused(nn.Module):
    def __init__(self, image_size: int, channels, vector_width: int, features_dim: int):
        super().__init__()
        self.views = _Encoder(image_size, channels, features_dim)
        self.vector = nn.Sequential(nn.Linear(VECTOR_DIM, vector_width), nn.ReLU(), nn.Linear(vector_width, vector_width), nn.ReLU())
        self.fuse = nn.Sequential(nn.Linear(features_dim + vector_width, features_dim), nn.LayerNorm(features_dim), nn.ReLU())

    def forward(self, obs: dict) -> torch.Tensor:
        img = obs["image"].float() / 255.0  # grayscale 0..255 (SB3 does not scale: normalize_images=False)
        return self.fuse(torch.cat([self.views(img), self.vector(obs["vector"].float())], dim=1))


class _Spaces:
    def __init__(self, image_size: int):
        self.spaces = {"image": type("S", (), {"shape": (2, image_size, image_size)})()}


def _image_size(space) -> int:
    return int(space.spaces["image"].shape[-1])


if _Base is not None:

    class BlockEncoder(_Base):
        """SB3 features extractor of the block env's ``Dict`` observation."""

        def __init__(self, observation_space, features_dim: int = 256, channels=(16, 32, 32), vector_width: int = 64):
            super().__init__(observation_space, features_dim)
            self.encoder = _Fused(_image_size(observation_space), channels, vector_width, features_dim)

        def forward(self, obs) -> torch.Tensor:
            return self.encoder(obs)

else:  # pragma: no cover - inference without SB3

    class BlockEncoder(nn.Module):
        def __init__(self, observation_space, features_dim: int = 256, channels=(16, 32, 32), vector_width: int = 64):
            super().__init__()
            self.features_dim = features_dim
            self.encoder = _Fused(_image_size(observation_space), channels, vector_width, features_dim)

        def forward(self, obs) -> torch.Tensor:
            return self.encoder(obs)


class BlockActor(SacActor):
    """The block agent's actor: the fused encoder, one action (a0)."""

    def __init__(self, config: BlockConfig):
        encoder = BlockEncoder(_Spaces(config.image_size), config.features_dim, config.channels, config.vector_width)
        super().__init__(encoder, config.features_dim, config.net_arch, 1)
        self.config = config


class BlockPolicy:
    """The trained block agent: ``act(obs)`` -> ``(1,)`` a0 in [-1, 1]. ``BlockPolicy.load(path)``
    reads the weights and the card beside them (``block.pt`` -> ``block.json``)."""

    def __init__(self, actor: BlockActor, seed: int = 0):
        self.actor = actor.eval()
        self.generator = torch.Generator().manual_seed(seed)

    @classmethod
    def load(cls, path: str | Path, seed: int = 0) -> BlockPolicy:
        path = Path(path)
        cfg = json.loads(path.with_suffix(".json").read_text())["config"]
        config = BlockConfig(
            image_size=cfg["image_size"], channels=tuple(cfg["channels"]), vector_width=cfg["vector_width"],
            features_dim=cfg["features_dim"], net_arch=tuple(cfg["net_arch"]),
        )
        actor = BlockActor(config)
        actor.load_state_dict(torch.load(path, map_location="cpu", weights_only=True))
        return cls(actor, seed)

    @torch.no_grad()
    def act(self, obs: dict, deterministic: bool = True) -> np.ndarray:
        x = {k: torch.as_tensor(np.asarray(v)[None]) for k, v in obs.items()}
        return self.actor(x, deterministic=deterministic, generator=self.generator).numpy()[0]
