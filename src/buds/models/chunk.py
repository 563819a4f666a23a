"""An action-chunking policy network in the style of ACT: one observation -> the next K actions.

Per camera the same encoder as BC-RNN (ResNet-18 trunk + spatial softmax + linear -> 64-d feature); the features
and the (normalised) proprioception go through an MLP to K x A outputs, squashed by tanh into the normalised
action range. Compared with ACT (Zhao et al., RSS 2023) it keeps the chunked output and, at run time, the
temporal ensembling (:class:`buds.policy.chunk.ChunkPolicy`), and leaves out the CVAE and the transformer:
a small baseline that trains on a CPU. The network is stateless; the action queue lives in the wrapper.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from buds import keys
from buds.errors import ConfigError
from buds.models.normalization import PolicyNormalization
from buds.models.visual_core import VisualCore


@dataclass(frozen=True)
class ChunkConfig:
    """Architecture of :class:`ChunkNet`. ``image_size`` is (W, H); ``proprio_keys`` concatenate in order."""

    cameras: tuple[str, ...] = ("overhead", "wrist")
    proprio_keys: tuple[str, ...] = (keys.EE_POSE,)
    proprio_dim: int = 3
    action_dim: int = 3
    image_size: tuple[int, int] = (128, 96)
    feature_dim: int = 64
    num_kp: int = 32
    encoder_width: float = 1.0
    encoder_stages: int = 4
    chunk_size: int = 10
    hidden: int = 512
    layers: int = 2

    def __post_init__(self):
        for name in (
            "proprio_dim",
            "action_dim",
            "feature_dim",
            "num_kp",
            "chunk_size",
            "hidden",
            "layers",
            "encoder_stages",
        ):
            value = getattr(self, name)
            low = 0 if name == "proprio_dim" else 1
            if not isinstance(value, int) or value < low:
                raise ConfigError(f"ChunkConfig.{name}={value!r}; must be an integer >= {low}")
        if not self.cameras and not self.proprio_dim:
            raise ConfigError("ChunkConfig: no cameras and proprio_dim=0; the network would see nothing")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"ChunkConfig.image_size={self.image_size}; need (W, H) with both >= 32")
        if not 0.05 <= self.encoder_width <= 1.0:
            raise ConfigError(f"ChunkConfig.encoder_width={self.encoder_width}; allowed: [0.05, 1.0]")


class ChunkNet(PolicyNormalization):
    """Images ``{camera: (B, 3, H, W)}`` float in [0, 255] + proprio (B, P) -> normalised actions (B, K, A)."""

    def __init__(self, config: ChunkConfig):
        super().__init__()
        self.config = c = config
        self.encoders = nn.ModuleDict(
            {cam: VisualCore(c.feature_dim, c.num_kp, c.encoder_width, c.encoder_stages) for cam in c.cameras}
        )
        width = c.feature_dim * len(c.cameras) + c.proprio_dim
        layers: list[nn.Module] = []
        for _ in range(c.layers):
            layers += [nn.Linear(width, c.hidden), nn.ReLU()]
            width = c.hidden
        self.mlp = nn.Sequential(*layers)
        self.decoder = nn.Linear(width, c.chunk_size * c.action_dim)
        self.register_normalization(c.action_dim, c.proprio_dim)

    def output_shape(self, input_shape=None) -> tuple[int, int]:
        """Per observation the network outputs a chunk: ``(chunk_size, action_dim)``."""
        return (self.config.chunk_size, self.config.action_dim)

    def forward(self, images: dict[str, torch.Tensor], proprio: torch.Tensor) -> torch.Tensor:
        """Normalised actions (B, K, A) in [-1, 1] for steps t .. t+K-1 from the observation at step t."""
        feats = [self.encoders[cam](images[cam]) for cam in self.config.cameras]
        feats.append(self.normalize_proprio(proprio))
        out = torch.tanh(self.decoder(self.mlp(torch.cat(feats, dim=-1))))
        return out.reshape(len(proprio), self.config.chunk_size, self.config.action_dim)

    def predict(self, images: dict[str, torch.Tensor], proprio: torch.Tensor) -> torch.Tensor:
        """Raw (unnormalised) actions (B, K, A)."""
        return self.unnormalize_actions(self(images, proprio))
