"""The paper's image augmentations (appendix table, imgaug originally), batched with kornia, keypoint-aware.

Beyond the paper's table, :data:`STRONG_COLOUR` adds colour changes far larger than a scene's lighting makes (the
whole hue circle, channel shuffles, grey, random colour-mixing convolutions): a point model trained with them cannot
lean on an object's colour and must find the point by shape and layout, which is what an unseen object shares with
the seen one (``ImageTrainConfig.colour_augment``; the paper's ImageNet-initialized network needed none of it).

Images are float (B, 3, H, W) on the 0-255 scale; keypoints (B, 2) are (u, v) pixels with the origin at the
top-left pixel's corner. Every random draw comes from the ``torch.Generator`` passed in; nothing global.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import kornia
import torch
import torch.nn.functional as F

from buds.errors import ConfigError, UnknownNameError
from buds.training.config import COLOUR_AUGMENTS

Range = tuple[float, float]


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges sampled uniformly per image (paper appendix, Table "Image Data Augmentation Parameters")."""

    linear_contrast: Range = (0.95, 1.05)
    add: Range = (-10.0, 10.0)
    gamma_contrast: Range = (0.95, 1.05)
    blur_sigma: Range = (0.0, 0.6)
    multiply_saturation: Range = (0.95, 1.05)
    noise_std: Range = (0.0, 3.1875)  # on the 0-255 scale
    scale: Range = (1.0, 1.2)
    translate_fraction: Range = (-0.08, 0.08)  # of width (u) and height (v), drawn independently
    rotate_deg: Range = (-15.0, 15.0)
    shear_deg: Range = (-8.0, 8.0)  # along u, as imgaug's single shear value
    cval: Range = (0.0, 20.0)  # fill value where the warp leaves the image ("constant" mode)
    edge_probability: float = 0.5  # share of images filled by repeating the edge instead ("edge" mode)
    # Not in the paper (0: off); see STRONG_COLOUR.
    hue_shift: Range = (0.0, 0.0)  # added to the hue, in turns of the colour circle
    channel_shuffle_probability: float = 0.0  # share of images whose R, G, B are permuted at random
    grayscale_probability: float = 0.0  # share of images turned grey
    random_conv_probability: float = 0.0  # share of images passed through a random 3x3 colour-mixing convolution
    negative_probability: float = 0.0  # share of images turned into their negative (255 - x; RandAugment's Invert)

    def __post_init__(self):
        for name in (
            "linear_contrast",
            "add",
            "gamma_contrast",
            "blur_sigma",
            "multiply_saturation",
            "noise_std",
            "scale",
            "translate_fraction",
            "rotate_deg",
            "shear_deg",
            "cval",
            "hue_shift",
        ):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ConfigError(f"AugmentConfig.{name}=({lo}, {hi}); the lower bound must not exceed the upper")
        for name in ("edge_probability", "channel_shuffle_probability", "grayscale_probability",
                     "random_conv_probability", "negative_probability"):  # fmt: skip
            if not 0 <= getattr(self, name) <= 1:
                raise ConfigError(f"AugmentConfig.{name}={getattr(self, name)}; allowed: [0, 1]")
        if self.blur_sigma[0] < 0 or self.noise_std[0] < 0 or self.scale[0] <= 0 or self.gamma_contrast[0] <= 0:
            raise ConfigError("AugmentConfig: blur_sigma, noise_std must be >= 0; scale, gamma_contrast > 0")


def _uniform(r: Range, n: int, g: torch.Generator) -> torch.Tensor:
    return r[0] + (r[1] - r[0]) * torch.rand(n, generator=g, device=g.device)


def affine_matrices(n: int, size: tuple[int, int], config: AugmentConfig, g: torch.Generator) -> torch.Tensor:
    """Random (n, 3, 3) affine maps in corner-origin pixel coordinates, about the image centre.

    p' = C T R Sh S C^-1 p: scale, shear along u, rotate, translate, with C the shift to the centre.
    """
    w, h = size
    s = _uniform(config.scale, n, g)
    sh = torch.deg2rad(_uniform(config.shear_deg, n, g))
    rot = torch.deg2rad(_uniform(config.rotate_deg, n, g))
    tu = _uniform(config.translate_fraction, n, g) * w
    tv = _uniform(config.translate_fraction, n, g) * h
    cos, sin = torch.cos(rot), torch.sin(rot)
    lin = torch.stack([torch.stack([cos, -sin], -1), torch.stack([sin, cos], -1)], -2)  # R (n, 2, 2)
    shear = torch.eye(2, device=g.device).repeat(n, 1, 1)
    shear[:, 0, 1] = torch.tan(sh)
    lin = lin @ shear * s[:, None, None]
    center = torch.tensor([w / 2, h / 2], device=g.device)
    m = torch.eye(3, device=g.device).repeat(n, 1, 1)
    m[:, :2, :2] = lin
    m[:, :2, 2] = center - (lin @ center) + torch.stack([tu, tv], -1)
    return m


def warp(images: torch.Tensor, m: torch.Tensor, cval: torch.Tensor, edge: torch.Tensor) -> torch.Tensor:
    """Warp (B, C, H, W) by corner-origin affine maps ``m`` (B, 3, 3); fill with ``cval`` (B,) or the edge."""
    b, c, h, w = images.shape
    # kornia's pixel coordinates put pixel centres at integers: shift by half a pixel on both sides.
    half = torch.eye(3, device=m.device).repeat(b, 1, 1)
    half[:, :2, 2] = 0.5
    m_idx = (torch.linalg.inv(half) @ m @ half)[:, :2].to(images.dtype)
    const = kornia.geometry.transform.warp_affine(images, m_idx, (h, w), padding_mode="zeros")
    inside = kornia.geometry.transform.warp_affine(torch.ones_like(images[:, :1]), m_idx, (h, w), padding_mode="zeros")
    const = const + (1 - inside) * cval.view(b, 1, 1, 1)
    if not edge.any():
        return const
    border = kornia.geometry.transform.warp_affine(images, m_idx, (h, w), padding_mode="border")
    return torch.where(edge.view(b, 1, 1, 1), border, const)


def photometric(images: torch.Tensor, config: AugmentConfig, g: torch.Generator) -> torch.Tensor:
    """LinearContrast, Add, GammaContrast, GaussianBlur, MultiplySaturation, AdditiveGaussianNoise."""
    b = images.shape[0]

    def per_image(r: Range) -> torch.Tensor:
        return _uniform(r, b, g).to(images).view(b, 1, 1, 1)

    x = 128 + per_image(config.linear_contrast) * (images - 128)
    x = (x + per_image(config.add)).clamp(0, 255)
    x = 255 * (x / 255) ** per_image(config.gamma_contrast)
    sigma = _uniform(config.blur_sigma, b, g).to(images).clamp(min=1e-3)
    x = kornia.filters.gaussian_blur2d(x, (5, 5), torch.stack([sigma, sigma], -1))
    hsv = kornia.color.rgb_to_hsv(x / 255)
    sat = (hsv[:, 1:2] * per_image(config.multiply_saturation)).clamp(0, 1)
    hue = hsv[:, :1]
    if tuple(config.hue_shift) != (0.0, 0.0):  # drawn only when on: the paper's augmentations keep their random stream
        hue = torch.remainder(hue + 2 * torch.pi * per_image(config.hue_shift), 2 * torch.pi)
    x = kornia.color.hsv_to_rgb(torch.cat([hue, sat, hsv[:, 2:]], 1)) * 255
    x = strong_colour(x, config, g)
    noise = torch.randn(x.shape, generator=g, device=g.device).to(x)
    x = x + noise * per_image(config.noise_std)
    return x.clamp(0, 255)


def strong_colour(images: torch.Tensor, config: AugmentConfig, g: torch.Generator) -> torch.Tensor:
    """Channel shuffle, grey and random convolutions on (B, 3, H, W) in [0, 255], each on its share of images.

    A random convolution (Lee et al. 2020, "Network Randomization") mixes the colours of each pixel's 3x3
    neighbourhood with Gaussian weights; its output is rescaled to the image's own mean and spread, so what it
    changes is colour and texture, not brightness.
    """
    b = images.shape[0]
    x = images

    def chosen(p: float) -> torch.Tensor:
        return (torch.rand(b, generator=g, device=g.device) < p).to(x.device)

    if config.channel_shuffle_probability > 0:
        perm = torch.argsort(torch.rand((b, 3), generator=g, device=g.device), dim=1).to(x.device)
        shuffled = torch.gather(x, 1, perm[:, :, None, None].expand_as(x))
        x = torch.where(chosen(config.channel_shuffle_probability).view(b, 1, 1, 1), shuffled, x)
    if config.grayscale_probability > 0:
        grey = kornia.color.rgb_to_grayscale(x / 255).expand_as(x) * 255
        x = torch.where(chosen(config.grayscale_probability).view(b, 1, 1, 1), grey, x)
    if config.random_conv_probability > 0:
        pick = chosen(config.random_conv_probability)
        if pick.any():
            n = int(pick.sum())
            kernels = torch.randn((n * 3, 3, 3, 3), generator=g, device=g.device).to(x) / 27**0.5
            sel = x[pick]
            h, w = sel.shape[-2:]
            padded = F.pad(sel, (1, 1, 1, 1), mode="replicate").reshape(1, n * 3, h + 2, w + 2)
            y = F.conv2d(padded, kernels, groups=n).reshape(sel.shape)  # image i's 3 channels meet only its own kernels
            dims = (1, 2, 3)
            y = (y - y.mean(dims, keepdim=True)) / y.std(dims, keepdim=True).clamp(min=1e-3)
            y = y * sel.std(dims, keepdim=True) + sel.mean(dims, keepdim=True)
            x = x.clone()
            x[pick] = y.clamp(0, 255)
    if config.negative_probability > 0:  # drawn only when on: "strong" keeps its random stream
        x = torch.where(chosen(config.negative_probability).view(b, 1, 1, 1), 255 - x, x)
    return x


STRONG_COLOUR = AugmentConfig(
    hue_shift=(-0.5, 0.5),
    channel_shuffle_probability=0.3,
    grayscale_probability=0.05,
    random_conv_probability=0.1,
)
# STRONG_COLOUR and, on a fifth of the images, the negative: light parts on dark become dark on light, which hue,
# channel shuffles and grey never do (an object whose brightness contrast is the other way round).
STRONG_NEGATIVE = replace(STRONG_COLOUR, negative_probability=0.2)
_COLOUR = {"paper": AugmentConfig(), "strong": STRONG_COLOUR, "strong_negative": STRONG_NEGATIVE}


def colour_config(name: str) -> AugmentConfig:
    """The augmentation of ``ImageTrainConfig.colour_augment``: ``paper`` (the appendix table), ``strong`` or
    ``strong_negative``."""
    if name not in _COLOUR:
        raise UnknownNameError("colour augmentation", name, COLOUR_AUGMENTS)
    return _COLOUR[name]


def augment(
    images: torch.Tensor,
    keypoints: torch.Tensor | None,
    generator: torch.Generator,
    config: AugmentConfig = AugmentConfig(),
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Augment images (B, 3, H, W) in [0, 255] and move ``keypoints`` (B, 2) with them.

    Returns the augmented images and the transformed keypoints (``None`` if none were given). Draws come
    from ``generator`` (its device is where the parameters are drawn; they are moved to the images' device).
    """
    b, _, h, w = images.shape
    m = affine_matrices(b, (w, h), config, generator).to(images.device)
    cval = _uniform(config.cval, b, generator).to(images)
    edge = (torch.rand(b, generator=generator, device=generator.device) < config.edge_probability).to(images.device)
    out = photometric(warp(images, m, cval, edge), config, generator)
    if keypoints is None:
        return out, None
    kp = torch.cat([keypoints, torch.ones_like(keypoints[:, :1])], 1)
    return out, (m.to(keypoints) @ kp[:, :, None])[:, :2, 0]


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator | None) -> torch.Tensor:
    """Shift each sequence of images (B, T, 3, H, W) by up to ``pad`` pixels each way, one shift per sequence (DrQ's
    pad-and-crop, with the border pixels repeated): the policy's image augmentation. ``pad`` 0 or no ``generator``
    (a validation batch) returns the images unchanged."""
    if pad <= 0 or generator is None:
        return images
    b, t, c, h, w = images.shape
    padded = F.pad(images.flatten(0, 1), (pad, pad, pad, pad), mode="replicate").view(b, t, c, h + 2 * pad, w + 2 * pad)
    dx, dy = torch.randint(0, 2 * pad + 1, (2, b), generator=generator, device=generator.device).cpu().tolist()
    return torch.stack([padded[i, :, :, dy[i] : dy[i] + h, dx[i] : dx[i] + w] for i in range(b)])


__all__ = [
    "STRONG_COLOUR",
    "STRONG_NEGATIVE",
    "AugmentConfig",
    "affine_matrices",
    "augment",
    "colour_config",
    "random_shift",
    "strong_colour",
]
