"""Spatial softmax (robomimic's ``SpatialSoftmax``): feature map -> expected (x, y) of learned keypoints."""

from __future__ import annotations

import torch
from torch import nn


class SpatialSoftmax(nn.Module):
    """(B, C, H, W) -> (B, 2 * num_kp): a 1x1 conv to ``num_kp`` maps, softmax over pixels, expected (x, y) in
    [-1, 1] per map (x first, then y, interleaved per keypoint as in robomimic)."""

    def __init__(self, in_channels: int, num_kp: int = 32, temperature: float = 1.0):
        super().__init__()
        self.num_kp = num_kp
        self.nets = nn.Conv2d(in_channels, num_kp, kernel_size=1)
        self.temperature = temperature

    def output_shape(self, input_shape: tuple[int, int, int] | None = None) -> tuple[int]:
        return (2 * self.num_kp,)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        x = self.nets(x).flatten(2)  # (B, K, H*W)
        attention = torch.softmax(x / self.temperature, dim=-1)
        ys, xs = torch.meshgrid(
            torch.linspace(-1, 1, h, device=x.device, dtype=x.dtype),
            torch.linspace(-1, 1, w, device=x.device, dtype=x.dtype),
            indexing="ij",
        )
        expected_x = (attention * xs.reshape(1, 1, -1)).sum(-1)
        expected_y = (attention * ys.reshape(1, 1, -1)).sum(-1)
        return torch.stack([expected_x, expected_y], dim=-1).reshape(b, -1)
