"""Augmentations keep keypoints on their pixel and draw only from the generator they are given."""

import dataclasses

import pytest
import torch

from buds.errors import UnknownNameError
from buds.training.augment import STRONG_COLOUR, AugmentConfig, augment, colour_config, random_shift, strong_colour
from buds.training.config import KeypointTrainConfig


def _blobs(b, h=48, w=64):
    images = torch.zeros(b, 3, h, w)
    kp = torch.zeros(b, 2)
    for i in range(b):
        r, c = 12 + i, 20 + 2 * i
        images[i, :, r - 1 : r + 2, c - 1 : c + 2] = 255
        kp[i] = torch.tensor([c + 0.5, r + 0.5])  # centre of the blob's middle pixel
    return images, kp


def test_keypoint_follows_its_pixel_within_one_pixel():
    images, kp = _blobs(12)
    out, moved = augment(images, kp, torch.Generator().manual_seed(3))
    h, w = images.shape[-2:]
    vv, uu = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
    for i in range(len(out)):
        weight = (out[i].mean(0) - 100).clamp(min=0)  # the blob, not fill or noise (<= ~40)
        found = torch.stack([(weight * uu).sum(), (weight * vv).sum()]) / weight.sum()
        assert (found - moved[i]).norm() < 1.0, (i, found, moved[i])
    assert (moved - kp).norm(dim=1).max() > 2  # the augmentation did move things


def test_seeded_and_in_range():
    images = torch.rand(4, 3, 48, 64, generator=torch.Generator().manual_seed(0)) * 255
    a, _ = augment(images, None, torch.Generator().manual_seed(7))
    b, _ = augment(images, None, torch.Generator().manual_seed(7))
    c, _ = augment(images, None, torch.Generator().manual_seed(8))
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert a.min() >= 0 and a.max() <= 255


def test_identity_config_changes_nothing():
    none = AugmentConfig(
        linear_contrast=(1, 1),
        add=(0, 0),
        gamma_contrast=(1, 1),
        blur_sigma=(0, 0),
        multiply_saturation=(1, 1),
        noise_std=(0, 0),
        scale=(1, 1),
        translate_fraction=(0, 0),
        rotate_deg=(0, 0),
        shear_deg=(0, 0),
    )
    images, kp = _blobs(2)
    out, moved = augment(images, kp, torch.Generator().manual_seed(0), none)
    assert torch.allclose(moved, kp)
    assert (out - images).abs().max() < 1.0


def _red(b=64, h=24, w=32):
    images = torch.zeros(b, 3, h, w)
    images[:, 0] = 200.0
    images[:, :, 8:16, 10:20] = torch.tensor([20.0, 20.0, 20.0]).view(1, 3, 1, 1)  # a dark patch: texture
    return images


def test_strong_colour_moves_keypoints_exactly_as_the_paper_augmentation():
    """Colour draws come after the warp: the same seed gives the same geometry, so the labels stay right."""
    images, kp = _blobs(8)
    _, paper_kp = augment(images, kp, torch.Generator().manual_seed(5), colour_config("paper"))
    _, strong_kp = augment(images, kp, torch.Generator().manual_seed(5), colour_config("strong"))
    assert torch.equal(paper_kp, strong_kp)


def test_strong_colour_makes_a_red_object_any_colour_and_the_paper_table_does_not():
    images = _red()
    dominant = {}
    for name in ("paper", "strong"):
        out, _ = augment(images, None, torch.Generator().manual_seed(1), colour_config(name))
        background = out[:, :, :4, :4].mean((2, 3))  # (B, 3) colour of the red part
        dominant[name] = background.argmax(1)
    assert (dominant["paper"] == 0).all()
    shares = torch.bincount(dominant["strong"], minlength=3).float() / len(images)
    assert shares.min() > 0.1, shares  # red, green and blue each lead in a fair share of images


def test_each_strong_colour_operation_keeps_brightness_in_range_and_changes_colour():
    images = _red(16)
    for field in ("channel_shuffle_probability", "grayscale_probability", "random_conv_probability"):
        config = dataclasses.replace(AugmentConfig(), **{field: 1.0})
        out = strong_colour(images, config, torch.Generator().manual_seed(2))
        assert out.shape == images.shape and out.min() >= 0 and out.max() <= 255
        changed = ((out - images).abs().amax((1, 2, 3)) > 10).float().mean()
        # A shuffle keeps red first in 2 of its 6 orders; the others change every image.
        assert changed >= (0.5 if field == "channel_shuffle_probability" else 1.0), (field, changed)
        if field == "random_conv_probability":  # rescaled to the image's own mean (less what clamping at 0 cuts)
            assert torch.allclose(out.mean((1, 2, 3)), images.mean((1, 2, 3)), atol=25)
    untouched = strong_colour(images, AugmentConfig(), torch.Generator().manual_seed(2))
    assert torch.equal(untouched, images)


def test_strong_colour_is_off_in_the_paper_table_and_named_in_the_config():
    assert colour_config("paper") == AugmentConfig()
    assert colour_config("strong") == STRONG_COLOUR
    with pytest.raises(UnknownNameError, match="strong"):
        colour_config("vivid")
    with pytest.raises(UnknownNameError, match="colour_augment"):
        KeypointTrainConfig(kind="keypoint", data="x.hdf5", out="o", colour_augment="vivid")


def test_random_shift_moves_a_whole_window_by_at_most_pad_pixels():
    g = torch.Generator().manual_seed(0)
    images = torch.arange(2 * 3 * 3 * 16 * 20, dtype=torch.float32).view(2, 3, 3, 16, 20)
    assert random_shift(images, 0, g) is images and random_shift(images, 2, None) is images  # validation
    out = random_shift(images, 2, g)
    assert out.shape == images.shape
    for b in range(2):
        # The interior of every frame is the original moved by one (dx, dy) in [-2, 2], the same for all T frames.
        found = [
            (dx, dy)
            for dx in range(-2, 3)
            for dy in range(-2, 3)
            if torch.equal(out[b, :, :, 2:-2, 2:-2], images[b, :, :, 2 + dy : 14 + dy, 2 + dx : 18 + dx])
        ]
        assert len(found) == 1, found
    assert not torch.equal(out, images)  # seed 0 moves at least one window


def test_strong_negative_turns_a_share_of_images_into_negatives_and_keeps_the_labels():
    """``strong_negative``: the strong table, and a fifth of the images as negatives (a light object on a dark
    ground becomes dark on light); the warp, and so the keypoints, are those of the other tables."""
    images = _red(16)
    out = strong_colour(images, dataclasses.replace(AugmentConfig(), negative_probability=1.0), torch.Generator())
    assert torch.equal(out, 255 - images)
    config = colour_config("strong_negative")
    assert config == dataclasses.replace(STRONG_COLOUR, negative_probability=0.2)
    images, kp = _blobs(20)
    images, kp = images.repeat(10, 1, 1, 1), kp.repeat(10, 1)
    g = torch.Generator().manual_seed(3)
    _, strong_kp = augment(images, kp, torch.Generator().manual_seed(3), STRONG_COLOUR)
    out, negative_kp = augment(images, kp, g, config)
    assert torch.equal(strong_kp, negative_kp)
    bright = out.mean((1, 2, 3)) > 127  # the blobs lie on black: only a negative is mostly bright
    assert 0.1 < bright.float().mean() < 0.3, bright.float().mean()
