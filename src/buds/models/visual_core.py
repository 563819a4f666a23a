"""The per-camera image encoder of the acting policies: ResNet-18 trunk, spatial softmax, linear (robomimic's)."""

from __future__ import annotations

import torch
from torch import nn

from buds.models.resnet import ImageNormalize, ResNet
from buds.models.spatial_softmax import SpatialSoftmax


class VisualCore(nn.Module):
    """(B, 3, H, W) float in [0, 255] -> (B, feature_dim): ResNet-18 trunk, spatial softmax, linear.

    ``stages`` < 4 keeps only the first ResNet stages: the spatial softmax then reads a larger, finer map
    (at 64x48 input: 8x6 with two stages, 2x2 with four)."""

    def __init__(self, feature_dim: int = 64, num_kp: int = 32, width: float = 1.0, stages: int = 4):
        super().__init__()
        self.normalize = ImageNormalize()
        self.backbone = ResNet(18, width=width, stages=stages)
        del self.backbone.fc
        self.pool = SpatialSoftmax(self.backbone.out_channels, num_kp)
        self.fc = nn.Linear(2 * num_kp, feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.pool(self.backbone.trunk(self.normalize(x))))

    def output_shape(self, input_shape=None) -> tuple[int]:
        """One feature vector per image: ``(feature_dim,)``."""
        return (self.fc.out_features,)
