"""Turning stored images into model input: uint8 (N, H, W, 3) -> float (N, 3, h, w) in [0, 255]."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def to_tensor(images: np.ndarray | torch.Tensor, size: tuple[int, int] | None = None) -> torch.Tensor:
    """uint8 (N, H, W, 3) (or (H, W, 3)) -> float32 (N, 3, h, w) in [0, 255], resized to ``size=(w, h)``."""
    x = torch.as_tensor(np.ascontiguousarray(images) if isinstance(images, np.ndarray) else images)
    if x.ndim == 3:
        x = x[None]
    x = x.permute(0, 3, 1, 2).float()
    return resize(x, size)


def resize(x: torch.Tensor, size: tuple[int, int] | None) -> torch.Tensor:
    """Resize float (N, C, H, W) to ``size=(w, h)`` (bilinear, antialiased); no-op when already that size."""
    if size is None or (x.shape[-1], x.shape[-2]) == tuple(size):
        return x
    return F.interpolate(x, size=(size[1], size[0]), mode="bilinear", antialias=True, align_corners=False)


def resize_uint8(images: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize uint8 (N, H, W, 3) images to ``size=(w, h)``, returning uint8 (N, h, w, 3)."""
    if (images.shape[2], images.shape[1]) == tuple(size):
        return images
    if len(images) == 0:
        return np.zeros((0, size[1], size[0], *images.shape[3:]), dtype=np.uint8)
    out = []
    for start in range(0, len(images), 256):  # bounded memory
        x = to_tensor(images[start : start + 256], size)
        out.append(x.round().clamp(0, 255).to(torch.uint8).permute(0, 2, 3, 1).numpy())
    return np.concatenate(out)
