"""Torch datasets over the files of :mod:`buds.data`: keypoint samples, restab samples, BC-RNN windows.

Images are resized once, at load time, to the model's input size and kept as uint8 tensors (C, H, W);
the training loop converts batches to float and augments them on the training device.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from buds.data.episodes import Episode
from buds.errors import DatasetError
from buds.models.image import resize_uint8, view_images


def _chw(images: np.ndarray, size: tuple[int, int]) -> torch.Tensor:
    """uint8 (N, H, W, 3) -> uint8 tensor (N, 3, h, w) at ``size=(w, h)``."""
    return torch.from_numpy(np.ascontiguousarray(resize_uint8(images, size))).permute(0, 3, 1, 2).contiguous()


class Repeat(Dataset):
    """``base`` repeated to ``length`` items (index i -> base[i % len(base)]): the paper's k-fold augmentation
    is ``Repeat(base, k * len(base))`` with a fresh random augmentation per item."""

    def __init__(self, base: Dataset, length: int):
        if len(base) == 0:
            raise DatasetError("the training split is empty; add episodes or lower valid_fraction")
        self.base, self.length = base, int(length)

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int):
        return self.base[i % len(self.base)]


class KeypointSamples(Dataset):
    """Items ``{"image": uint8 (3, h, w), "keypoint": float (2,)}`` with keypoints in model-input pixels."""

    def __init__(self, images: np.ndarray, keypoints: np.ndarray, size: tuple[int, int]):
        h, w = images.shape[1:3]
        self.images = _chw(images, size)
        self.keypoints = torch.as_tensor(keypoints * np.array([size[0] / w, size[1] / h]), dtype=torch.float32)

    def __len__(self) -> int:
        return len(self.images)

    def __getitem__(self, i: int) -> dict:
        return {"image": self.images[i], "keypoint": self.keypoints[i]}


class RestabSamples(Dataset):
    """Items ``{"images": uint8 (N_in, 3, h, w), "label": float ()}`` (and ``"offset"`` float (3,) where
    ``offsets`` (N, 3) are given); ``views`` holds one uint8 (N, H, W, 3) array per classifier input
    (:func:`buds.models.classifier.input_views`), resized here to ``size``."""

    def __init__(self, views: list[np.ndarray], labels: np.ndarray, size: tuple[int, int], offsets=None):
        self.images = torch.stack([_chw(v, size) for v in views], dim=1)
        self.labels = torch.as_tensor(labels, dtype=torch.float32)
        self.offsets = None if offsets is None else torch.as_tensor(offsets, dtype=torch.float32)

    def __len__(self) -> int:
        return len(self.labels)

    def __getitem__(self, i: int) -> dict:
        item = {"images": self.images[i], "label": self.labels[i]}
        if self.offsets is not None:
            item["offset"] = self.offsets[i]
        return item


class SequenceWindows(Dataset):
    """BC-RNN training windows of ``seq_len`` steps, one starting at every step of every episode.

    ``cameras`` are the image inputs: camera names, or names of ``crops`` (:func:`buds.models.image.view_images`).

    Windows running past an episode's end repeat its last step (robomimic's padding) and are masked out of
    the loss. Items: ``{"images": {camera: uint8 (T, 3, h, w)}, "proprio": (T, P), "actions": (T, A),
    "mask": bool (T,)}``.
    """

    def __init__(self, episodes: list[Episode], cameras, proprio_keys, seq_len: int, size: tuple[int, int], crops=()):
        self.seq_len = seq_len
        self.images = {c: [_chw(view_images(ep.obs, c, crops), size) for ep in episodes] for c in cameras}
        self.proprio = [proprio_array(ep, proprio_keys) for ep in episodes]
        self.actions = [torch.as_tensor(ep.actions, dtype=torch.float32) for ep in episodes]
        self.index = [(e, t) for e, ep in enumerate(episodes) for t in range(len(ep))]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        e, start = self.index[i]
        n = len(self.actions[e])
        steps = torch.arange(start, start + self.seq_len)
        mask = steps < n
        steps = steps.clamp(max=n - 1)
        return {
            "images": {c: v[e][steps] for c, v in self.images.items()},
            "proprio": self.proprio[e][steps],
            "actions": self.actions[e][steps],
            "mask": mask,
        }


def proprio_array(ep: Episode, proprio_keys) -> torch.Tensor:
    """(T, P) float32 concatenation of ``proprio_keys`` of one episode ((T, 0) if there are none)."""
    parts = [np.asarray(ep.obs[k], dtype=np.float32).reshape(len(ep), -1) for k in proprio_keys]
    return torch.as_tensor(np.concatenate(parts, 1) if parts else np.zeros((len(ep), 0), np.float32))
