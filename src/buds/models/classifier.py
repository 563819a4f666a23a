"""Restabilizing classifier f^r: camera images -> one logit, "a new stabilizing point is needed"."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from buds.errors import ConfigError
from buds.models.image import to_tensor
from buds.models.resnet import ImageNormalize, ResNet


@dataclass(frozen=True)
class ClassifierConfig:
    """Architecture of :class:`RestabClassifier`. ``image_size`` is (W, H) of the model input."""

    depth: int = 34
    cameras: tuple[str, ...] = ("overhead", "side")
    image_size: tuple[int, int] = (640, 480)
    width: float = 1.0  # ResNet width multiplier (1 = torchvision's layout)

    def __post_init__(self):
        if self.depth not in (18, 34):
            raise ConfigError(f"ClassifierConfig.depth={self.depth}; allowed: 18 or 34")
        if not 0.0 < self.width <= 1.0:
            raise ConfigError(f"ClassifierConfig.width={self.width}; allowed: (0, 1]")
        if not self.cameras:
            raise ConfigError("ClassifierConfig.cameras is empty; name at least one camera")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"ClassifierConfig.image_size={self.image_size}; need (W, H) with both >= 32")


class RestabClassifier(nn.Module):
    """Images (B, N_cam, 3, H, W) float in [0, 255] -> logits (B,). One ResNet shared by the cameras; the
    pooled 512-d features of each camera are concatenated and mapped to one logit.

    ``threshold`` (a buffer, saved with the weights) is the probability at which the classifier fires at run
    time; training sets it to the value that maximises F1 on the validation episodes (0.5 until then).
    """

    def __init__(self, config: ClassifierConfig):
        super().__init__()
        self.config = config
        self.normalize = ImageNormalize()
        self.backbone = ResNet(config.depth, width=config.width)
        del self.backbone.fc
        self.fc = nn.Linear(self.backbone.out_channels * len(config.cameras), 1)
        self.register_buffer("threshold", torch.tensor(0.5))

    def output_shape(self, input_shape: tuple[int, ...] | None = None) -> tuple[()]:
        """One logit per sample: ``forward`` returns (B,)."""
        return ()

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        b, n = images.shape[:2]
        feats = self.backbone.trunk(self.normalize(images.flatten(0, 1)))
        feats = feats.mean(dim=(2, 3)).reshape(b, n * self.backbone.out_channels)
        return self.fc(feats)[:, 0]

    def loss(self, images: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        return nn.functional.binary_cross_entropy_with_logits(self(images), labels.float())

    @torch.no_grad()
    def predict(self, images: dict[str, np.ndarray]) -> float:
        """Runtime: ``images[camera]`` uint8 (H, W, 3) -> probability that restabilizing is needed."""
        device = next(self.parameters()).device
        x = torch.stack([to_tensor(images[c], self.config.image_size)[0] for c in self.config.cameras])
        return float(torch.sigmoid(self(x[None].to(device)))[0])
