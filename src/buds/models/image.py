"""Turning stored images into model input: uint8 (N, H, W, 3) -> float (N, 3, h, w) in [0, 255]."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F

from buds import keys
from buds.errors import ConfigError

# A policy input cut from a camera image: (input name, camera, u0, v0, u1, v1), the box as fractions of the image's
# width (u) and height (v). The crop keeps the stored image's pixels (a sharper view of a part of the frame) and is
# then resized to the policy's image size like any camera.
Crop = tuple[str, str, float, float, float, float]
# An input cut around the stabilizer's TCP as a static camera sees it: (camera, width, height), the window as
# fractions of the camera's image. It moves with the hold, so what lies next to the held point (a fresh cut beside
# the pads) lands in the same place of the input whatever the point (docs/learning.md, fourteenth pass).
PointCrop = tuple[str, float, float]


def check_point_crops(crops, where: str) -> tuple[PointCrop, ...]:
    """``crops`` as a tuple of :data:`PointCrop` tuples (JSON gives lists).

    Raises:
        ConfigError: an entry that is not (camera, width, height) with both fractions in (0, 1], or a camera twice.
    """
    out = []
    for crop in crops:
        try:
            camera, fw, fh = crop
            fw, fh = float(fw), float(fh)
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: point crop {crop!r}; need (camera, width, height)") from None
        if not (isinstance(camera, str) and camera):
            raise ConfigError(f"{where}: point crop {crop!r}; the camera must be a non-empty string")
        if not (0.0 < fw <= 1.0 and 0.0 < fh <= 1.0):
            raise ConfigError(f"{where}: point crop of {camera!r} is {fw} x {fh}; need both fractions in (0, 1]")
        out.append((camera, fw, fh))
    cameras = [c[0] for c in out]
    if len(set(cameras)) != len(cameras):
        raise ConfigError(f"{where}: point crops name the cameras {cameras}; give each camera one crop")
    return tuple(out)


def point_crop_name(camera: str) -> str:
    """The input name of a :data:`PointCrop` of ``camera``."""
    return f"{camera}_at_stabilizer"


def crop_around(images: np.ndarray, centres: np.ndarray, fraction: tuple[float, float]) -> np.ndarray:
    """Windows of ``fraction`` (width, height) of each image (N, H, W, 3), centred on ``centres`` (N, 2) pixels
    (u, v); a window that would leave the image is moved inside it, and a non-finite centre (a point behind the
    camera) gives the image's centre. Returns uint8 (N, h, w, 3)."""
    n, height, width = images.shape[:3]
    w = min(width, max(1, round(fraction[0] * width)))
    h = min(height, max(1, round(fraction[1] * height)))
    centres = np.asarray(centres, float).reshape(n, 2)
    out = np.empty((n, h, w, *images.shape[3:]), dtype=images.dtype)
    for i in range(n):
        u, v = centres[i] if np.all(np.isfinite(centres[i])) else (width / 2, height / 2)
        u0 = int(np.clip(round(u - w / 2), 0, width - w))
        v0 = int(np.clip(round(v - h / 2), 0, height - h))
        out[i] = images[i, v0 : v0 + h, u0 : u0 + w]
    return out


def check_crops(crops, where: str) -> tuple[Crop, ...]:
    """``crops`` as a tuple of :data:`Crop` tuples (JSON gives lists).

    Raises:
        ConfigError: an entry that is not (name, camera, u0, v0, u1, v1) with 0 <= u0 < u1 <= 1 and 0 <= v0 < v1 <= 1,
            or two with one name.
    """
    out = []
    for crop in crops:
        try:
            name, camera, u0, v0, u1, v1 = crop
            box = tuple(float(x) for x in (u0, v0, u1, v1))
        except (TypeError, ValueError):
            raise ConfigError(f"{where}: crop {crop!r}; need (name, camera, u0, v0, u1, v1)") from None
        if not (isinstance(name, str) and isinstance(camera, str) and name and camera):
            raise ConfigError(f"{where}: crop {crop!r}; name and camera must be non-empty strings")
        if not (0.0 <= box[0] < box[2] <= 1.0 and 0.0 <= box[1] < box[3] <= 1.0):
            raise ConfigError(f"{where}: crop {name!r} box {box}; need 0 <= u0 < u1 <= 1 and 0 <= v0 < v1 <= 1")
        out.append((name, camera, *box))
    names = [c[0] for c in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"{where}: crop names {names} repeat; give each crop its own name")
    return tuple(out)


def view_images(obs: Mapping[str, np.ndarray], name: str, crops: tuple[Crop, ...] = ()) -> np.ndarray:
    """The uint8 (..., H, W, 3) images of the policy input ``name``: ``obs["<name>_rgb"]``, or the crop ``name`` of
    its camera's images."""
    for crop_name, camera, u0, v0, u1, v1 in crops:
        if crop_name == name:
            images = obs[keys.image_key(camera)]
            h, w = images.shape[-3:-1]
            return images[..., round(v0 * h) : round(v1 * h), round(u0 * w) : round(u1 * w), :]
    return obs[keys.image_key(name)]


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
