"""Restabilize sets: images of the task's cameras labelled 0 (keep holding) / 1 (a new point is needed).

Layout::

    data/episode_N/<camera>_rgb   (T, H, W, 3) uint8, one dataset per camera
    data/episode_N/label          (T,) uint8 in {0, 1}
    data/episode_N/step           (T,) int64, step index within the rollout
    attrs of episode_N: episode (rollout index), num_samples
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import h5py
import numpy as np

from buds import keys
from buds.data.h5append import append_group, create_file, dumps_meta, open_dataset, open_for_append, read_array
from buds.errors import DatasetError


class RestabSetWriter:
    """Buffers one rollout's labelled images and appends it as ``data/episode_N`` on ``end_episode``."""

    def __init__(self, path: str | os.PathLike, cameras: tuple[str, ...] | list[str], meta: dict | None = None):
        """Args: path: HDF5 file (created or appended to); cameras: names whose images each step carries."""
        self.path = os.fspath(path)
        self.cameras = tuple(cameras)
        if not os.path.exists(self.path):
            attrs = {keys.ENV_ARGS: dumps_meta(meta or {}), "cameras": dumps_meta(list(self.cameras))}
            create_file(self.path, "restab", attrs)
        self._num_episodes = open_for_append(self.path, "restab", keys.EPISODE_PREFIX)
        self._steps: list[tuple[dict[str, np.ndarray], int, int]] = []

    @property
    def num_episodes(self) -> int:
        return self._num_episodes

    def add_step(self, images: dict[str, np.ndarray], label: int, step: int | None = None) -> None:
        """Buffer one labelled step: ``images[camera]`` (H, W, 3) uint8 for every camera; ``label`` 0 or 1."""
        missing = [c for c in self.cameras if c not in images]
        if missing:
            raise DatasetError(f"images lack cameras {missing}; expected {list(self.cameras)}")
        if label not in (0, 1):
            raise DatasetError(f"label must be 0 or 1, got {label!r}")
        for cam in self.cameras:
            im = images[cam]
            if im.ndim != 3 or im.shape[2] != 3 or im.dtype != np.uint8:
                raise DatasetError(f"images[{cam!r}] must be uint8 (H, W, 3), got {im.dtype}{im.shape}")
        step = len(self._steps) if step is None else int(step)
        self._steps.append(({c: np.array(images[c]) for c in self.cameras}, int(label), step))

    def end_episode(self, episode: int | None = None) -> int:
        """Write the buffered rollout; ``episode`` is its rollout index (defaults to the file's count)."""
        if not self._steps:
            raise DatasetError("end_episode() called with no steps; call add_step() first")
        steps, self._steps = self._steps, []
        index = self._num_episodes

        def write(group: h5py.Group) -> int:
            for cam in self.cameras:
                group.create_dataset(keys.image_key(cam), data=np.stack([s[0][cam] for s in steps]))
            group.create_dataset(keys.LABEL, data=np.array([s[1] for s in steps], dtype=np.uint8))
            group.create_dataset(keys.STEP, data=np.array([s[2] for s in steps], dtype=np.int64))
            group.attrs[keys.EPISODE] = index if episode is None else int(episode)
            group.attrs[keys.NUM_SAMPLES] = len(steps)
            return len(steps)

        append_group(self.path, f"{keys.EPISODE_PREFIX}{index}", write)
        self._num_episodes += 1
        return index

    def discard_episode(self) -> None:
        self._steps = []

    def __enter__(self) -> RestabSetWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and self._steps:
            self.end_episode()
        self._steps = []


@dataclass
class RestabSet:
    """A restab set in memory, N samples over all episodes."""

    images: dict[str, np.ndarray]  # camera -> (N, H, W, 3) uint8
    labels: np.ndarray  # (N,) uint8
    episodes: np.ndarray  # (N,) int
    steps: np.ndarray  # (N,) int

    def __len__(self) -> int:
        return len(self.labels)

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self.images)


def read_restab_set(path: str | os.PathLike, cameras: list[str] | None = None) -> RestabSet:
    """Load a restab-set file (all cameras, or ``cameras``) into memory.

    Raises:
        DatasetError: missing/unreadable file, no episodes, or a camera absent.
    """
    import json

    with open_dataset(path, "restab") as f:
        data = f[keys.DATA]
        cameras = list(cameras or json.loads(data.attrs.get("cameras", "[]")))
        names = sorted((n for n in data if n.startswith(keys.EPISODE_PREFIX)), key=lambda n: int(n.split("_")[-1]))
        if not names:
            raise DatasetError(f"{path}: restab set has no episodes")
        images: dict[str, list[np.ndarray]] = {c: [] for c in cameras}
        labels, episodes, steps = [], [], []
        for name in names:
            g = data[name]
            for cam in cameras:
                if keys.image_key(cam) not in g:
                    raise DatasetError(f"{path}: data/{name} has no {keys.image_key(cam)}; it has {sorted(g)}")
                images[cam].append(read_array(path, g, keys.image_key(cam)))
            labels.append(read_array(path, g, keys.LABEL))
            steps.append(read_array(path, g, keys.STEP))
            episodes.append(np.full(len(labels[-1]), int(g.attrs.get(keys.EPISODE, len(episodes)))))
        return RestabSet(
            images={c: np.concatenate(v) for c, v in images.items()},
            labels=np.concatenate(labels),
            episodes=np.concatenate(episodes),
            steps=np.concatenate(steps),
        )
