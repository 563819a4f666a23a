"""Keypoint heatmap model (f^k and f^g): ResNet encoder + upsampling decoder -> one heatmap at input size.

Pixel convention (docs/architecture.md, Conventions): a keypoint (u, v) has its origin at the top-left pixel's corner, so pixel
(row i, column j) has its centre at (j + 0.5, i + 0.5). Targets are Gaussians with sigma = 8 px at 640 px
width, scaled with width; the loss is binary cross-entropy; the keypoint is the heatmap's peak refined to
sub-pixel precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from buds.errors import ConfigError
from buds.models.image import to_tensor
from buds.models.resnet import ImageNormalize, ResNet

PAPER_SIGMA_PX, PAPER_WIDTH_PX = 8.0, 640


def check_decoder_channels(owner: str, channels) -> tuple[int, int, int, int]:
    """``channels`` as four ints >= 1, deepest first; a :class:`ConfigError` naming ``owner`` otherwise."""
    try:
        out = tuple(int(c) for c in channels)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 4 or min(out) < 1:
        raise ConfigError(f"{owner}.decoder_channels={channels!r}; need four channel counts >= 1, deepest first")
    return out


def heatmap_sigma(width_px: int) -> float:
    """Target Gaussian sigma in pixels for images ``width_px`` wide (8 px at 640 px)."""
    return PAPER_SIGMA_PX * width_px / PAPER_WIDTH_PX


@dataclass(frozen=True)
class HeatmapConfig:
    """Architecture of :class:`KeypointHeatmapNet`. ``image_size`` is (W, H) of the model input."""

    depth: int = 34
    image_size: tuple[int, int] = (640, 480)
    decoder_channels: tuple[int, int, int, int] = (256, 128, 64, 32)
    sigma: float = 0.0  # target Gaussian sigma (px of the model input); 0: the paper's 8 px at 640 px width
    width: float = 1.0  # width multiplier of the ResNet and the decoder (1: torchvision's layout, the paper's)

    def __post_init__(self):
        if self.depth not in (18, 34):
            raise ConfigError(f"HeatmapConfig.depth={self.depth}; allowed: 18 or 34")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"HeatmapConfig.image_size={self.image_size}; need (W, H) with both >= 32")
        object.__setattr__(self, "decoder_channels", check_decoder_channels("HeatmapConfig", self.decoder_channels))
        if self.sigma < 0:
            raise ConfigError(f"HeatmapConfig.sigma={self.sigma}; need >= 0 (0: the paper's rule)")
        if not 0.0 < self.width <= 1.0:
            raise ConfigError(f"HeatmapConfig.width={self.width}; allowed: (0, 1]")

    @property
    def sigma_px(self) -> float:
        return float(self.sigma) if self.sigma > 0 else heatmap_sigma(self.image_size[0])


class UpBlock(nn.Module):
    """Upsample to the skip connection's size, concatenate, two 3x3 conv-BN-ReLU."""

    def __init__(self, in_ch: int, skip_ch: int, out_ch: int):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(in_ch + skip_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
            nn.Conv2d(out_ch, out_ch, 3, padding=1, bias=False),
            nn.BatchNorm2d(out_ch),
            nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        return self.conv(torch.cat([x, skip], dim=1))


class KeypointHeatmapNet(nn.Module):
    """Images (B, 3, H, W) float in [0, 255] -> heatmap logits (B, H, W) at the input size."""

    def __init__(self, config: HeatmapConfig):
        super().__init__()
        self.config = config
        self.normalize = ImageNormalize()
        self.backbone = ResNet(config.depth, width=config.width)
        del self.backbone.fc  # unused; keeps the state dict free of dead weights
        c = tuple(max(8, round(ch * config.width)) for ch in config.decoder_channels)
        w = self.backbone.widths  # the stem and layer1 share widths[0]
        self.up = nn.ModuleList(
            [
                UpBlock(w[3], w[2], c[0]),
                UpBlock(c[0], w[1], c[1]),
                UpBlock(c[1], w[0], c[2]),
                UpBlock(c[2], w[0], c[3]),
            ]
        )
        self.head = nn.Sequential(nn.Conv2d(c[3], c[3], 3, padding=1), nn.ReLU(inplace=True), nn.Conv2d(c[3], 1, 1))
        nn.init.constant_(self.head[-1].bias, prior_logit(config))

    def output_shape(self, input_shape: tuple[int, int, int]) -> tuple[int, int]:
        """(H, W) for an input of shape (3, H, W)."""
        return tuple(input_shape[1:])

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        stem, l1, l2, l3, l4 = self.backbone.features(self.normalize(images))
        x = l4
        for block, skip in zip(self.up, (l3, l2, l1, stem), strict=True):
            x = block(x, skip)
        x = F.interpolate(x, size=images.shape[-2:], mode="bilinear", align_corners=False)
        return self.head(x)[:, 0]

    def loss(self, images: torch.Tensor, keypoints: torch.Tensor) -> torch.Tensor:
        """BCE between predicted heatmaps and Gaussian targets at ``keypoints`` (B, 2) (u, v) pixels."""
        logits = self(images)
        target = gaussian_heatmap(keypoints, logits.shape[-2:], self.config.sigma_px)
        return F.binary_cross_entropy_with_logits(logits, target)

    @torch.no_grad()
    def predict(self, images: np.ndarray) -> np.ndarray:
        """Runtime: uint8 images (N, H, W, 3) (or one (H, W, 3)) of any size -> keypoints (N, 2) (u, v) in
        those images' pixels."""
        images = np.asarray(images)
        single = images.ndim == 3
        images = images[None] if single else images
        h, w = images.shape[1:3]
        device = next(self.parameters()).device
        x = to_tensor(images, self.config.image_size).to(device)
        uv = heatmap_peak(self(x)).cpu().numpy()
        uv *= np.array([w / self.config.image_size[0], h / self.config.image_size[1]], dtype=np.float32)
        return uv[0] if single else uv


def prior_logit(config: HeatmapConfig) -> float:
    """The logit of a target pixel's mean value, where the heatmap's output bias starts (RetinaNet's prior
    initialisation): a Gaussian target sums to 2πσ² over W·H pixels. Started at 0 (sigmoid 0.5 everywhere) the
    model spends its first epochs learning that almost every pixel is 0 before it learns where the point is."""
    w, h = config.image_size
    p = min(0.5, 2 * math.pi * config.sigma_px**2 / (w * h))
    return math.log(p / (1 - p))


def gaussian_heatmap(keypoints: torch.Tensor, size: tuple[int, int], sigma: float) -> torch.Tensor:
    """Target heatmaps (B, H, W) in [0, 1], peak 1 at each keypoint (B, 2) (u, v), at pixel centres."""
    h, w = size
    u = torch.arange(w, device=keypoints.device, dtype=keypoints.dtype) + 0.5
    v = torch.arange(h, device=keypoints.device, dtype=keypoints.dtype) + 0.5
    du = (u[None, None, :] - keypoints[:, 0, None, None]) ** 2
    dv = (v[None, :, None] - keypoints[:, 1, None, None]) ** 2
    return torch.exp(-(du + dv) / (2 * sigma**2))


def heatmap_peak(logits: torch.Tensor) -> torch.Tensor:
    """Keypoints (B, 2) (u, v) from heatmap logits (B, H, W): the arg-max pixel, refined by fitting a parabola
    to the log-probabilities of its neighbours along each axis (exact for a Gaussian peak); NaN for a heatmap with
    a non-finite logit."""
    b, h, w = logits.shape
    logp = F.logsigmoid(logits.float())
    flat = logp.flatten(1).argmax(1)
    row, col = flat // w, flat % w
    idx = torch.arange(b, device=logits.device)

    def offset(center, minus, plus):
        denom = minus - 2 * center + plus
        off = torch.where(denom < 0, 0.5 * (minus - plus) / denom.clamp(max=-1e-12), torch.zeros_like(center))
        return off.clamp(-0.5, 0.5)

    c = logp[idx, row, col]
    left = logp[idx, row, (col - 1).clamp(min=0)]
    right = logp[idx, row, (col + 1).clamp(max=w - 1)]
    up = logp[idx, (row - 1).clamp(min=0), col]
    down = logp[idx, (row + 1).clamp(max=h - 1), col]
    at_edge_u = (col == 0) | (col == w - 1)
    at_edge_v = (row == 0) | (row == h - 1)
    du = torch.where(at_edge_u, torch.zeros_like(c), offset(c, left, right))
    dv = torch.where(at_edge_v, torch.zeros_like(c), offset(c, up, down))
    uv = torch.stack([col.float() + 0.5 + du, row.float() + 0.5 + dv], dim=1)
    # A heatmap with a NaN or infinite logit has no peak: its keypoint is NaN, which the runtime refuses, rather than
    # the arg-max of garbage (a finite corner pixel).
    broken = ~torch.isfinite(logits.flatten(1)).all(1)
    return torch.where(broken[:, None], torch.full_like(uv, float("nan")), uv)


def crop_origins(centers: np.ndarray, size: int) -> np.ndarray:
    """Top-left pixel (N, 2) int of the ``size``×``size`` crops centred on ``centers`` (N, 2) (u, v)."""
    return np.floor(np.asarray(centers, dtype=float) - size / 2 + 0.5).astype(int)


def crop_images(images: np.ndarray, origins: np.ndarray, size: int) -> np.ndarray:
    """``size``×``size`` crops (N, size, size, C) of images (N, H, W, C) at ``origins`` (N, 2) (u, v); pixels
    outside an image repeat its edge."""
    n, h, w = images.shape[:3]
    out = np.empty((n, size, size, *images.shape[3:]), dtype=images.dtype)
    for i, (u0, v0) in enumerate(np.asarray(origins, dtype=int)):
        cols = np.clip(np.arange(u0, u0 + size), 0, w - 1)
        rows = np.clip(np.arange(v0, v0 + size), 0, h - 1)
        out[i] = images[i][rows[:, None], cols[None, :]]
    return out


class RefinedPointNet:
    """Coarse to fine: ``coarse`` finds the point on the whole image (downscaled to its input), ``fine`` looks
    again at a crop of the full-resolution image centred there (its input size: the crop, no rescaling) and
    places the point to the image's own pixel. A point model is only as precise as the pixels it sees; this
    sees the stored pixels where it matters at a fraction of the cost of a full-resolution network.

    ``jitter_px``: the fine model trained on crops whose centre missed the point by up to this many pixels per axis
    (``KeypointTrainConfig.refine_jitter_px``). A fine point further than that from the coarse one (√2 · jitter)
    is a correction it never learned: the coarse point is kept. On Jacket Zip's unseen easy jacket the fine grasp
    stage moved every point 23–26 px off a coarse point 5 px from the slider (docs/learning.md); on the training
    jackets it moved them 0.5–3.5 px. ``None``: every fine point is kept.
    """

    def __init__(self, coarse: KeypointHeatmapNet, fine: KeypointHeatmapNet, jitter_px: float | None = None):
        if fine.config.image_size[0] != fine.config.image_size[1]:
            raise ConfigError(f"the fine model's input must be square (a crop), not {fine.config.image_size}")
        self.coarse, self.fine = coarse, fine
        self.crop = int(fine.config.image_size[0])
        self.max_shift_px = None if jitter_px is None else float(np.hypot(jitter_px, jitter_px))

    def predict(self, images: np.ndarray) -> np.ndarray:
        images = np.asarray(images)
        single = images.ndim == 3
        images = images[None] if single else images
        coarse = self.coarse.predict(images)
        origins = crop_origins(coarse, self.crop)
        uv = self.fine.predict(crop_images(images, origins, self.crop)) + origins
        if self.max_shift_px is not None:
            beyond = np.linalg.norm(uv - coarse, axis=1) > self.max_shift_px  # NaN (no peak) is not beyond: kept
            uv = np.where(beyond[:, None], coarse, uv)
        return uv[0] if single else uv
