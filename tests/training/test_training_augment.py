"""Augmentations keep keypoints on their pixel and draw only from the generator they are given."""

import torch

from buds.training.augment import AugmentConfig, augment, random_shift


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
