"""Keypoint sets: images with one annotated keypoint each (stabilizing or grasp point), plus evaluation data.

Layout::

    data/sample_N/image         (H, W, 3) uint8
    data/sample_N/keypoint      (2,) float32 (u, v) pixels, origin at the top-left pixel's corner, u right
    data/sample_N/depth         (H, W) float32 metres, 0 = invalid            (optional)
    data/sample_N/region        (H, W) bool, pixels inside the valid region   (optional)
    data/sample_N/point_world   (3,) float32 metres                           (optional)
    data/sample_N/K             (3, 3) float32 intrinsics                      (optional)
    data/sample_N/T_world_cam   (4, 4) float32 camera-to-world, OpenCV axes    (optional)
    attrs of sample_N: camera, task, episode, seed
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import h5py
import numpy as np

from buds import keys
from buds.data.h5append import (
    append_group,
    create_file,
    dumps_meta,
    open_dataset,
    open_for_append,
    read_array,
    write_array,
)
from buds.errors import DatasetError

OPTIONAL_FIELDS = {
    keys.DEPTH: ("float32", 2),
    keys.REGION: ("bool", 2),
    keys.POINT_WORLD: ("float32", (3,)),
    keys.INTRINSICS: ("float32", (3, 3)),
    keys.T_WORLD_CAM: ("float32", (4, 4)),
}


def sample_name(index: int) -> str:
    return f"{keys.SAMPLE_PREFIX}{index}"


class KeypointSetWriter:
    """Appends annotated samples to a keypoint-set file; each ``add`` is on disk when it returns."""

    def __init__(self, path: str | os.PathLike, meta: dict | None = None):
        """Args: path: HDF5 file (created if missing, else appended to); meta: JSON metadata."""
        self.path = os.fspath(path)
        if not os.path.exists(self.path):
            create_file(self.path, "keypoints", {keys.ENV_ARGS: dumps_meta(meta or {})})
        self._num_samples = open_for_append(self.path, "keypoints", keys.SAMPLE_PREFIX)

    @property
    def num_samples(self) -> int:
        return self._num_samples

    def add(
        self,
        image: np.ndarray,
        keypoint,
        *,
        camera: str,
        task: str,
        episode: int = -1,
        seed: int = -1,
        depth: np.ndarray | None = None,
        region: np.ndarray | None = None,
        point_world=None,
        K=None,
        T_world_cam=None,
    ) -> int:
        """Write one sample and return its index. ``image`` (H, W, 3) uint8, ``keypoint`` (u, v) pixels,
        ``depth`` (H, W) metres, ``region`` (H, W) bool, ``point_world`` (3,) metres, ``K`` (3, 3),
        ``T_world_cam`` (4, 4)."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise DatasetError(f"image must be uint8 (H, W, 3), got {image.dtype}{image.shape}")
        h, w = image.shape[:2]
        fields = {keys.IMAGE: image, keys.KEYPOINT: np.asarray(keypoint, dtype=np.float32).reshape(2)}
        given = {
            keys.DEPTH: depth,
            keys.REGION: region,
            keys.POINT_WORLD: point_world,
            keys.INTRINSICS: K,
            keys.T_WORLD_CAM: T_world_cam,
        }
        for name, value in given.items():
            if value is None:
                continue
            dtype, shape = OPTIONAL_FIELDS[name]
            value = np.asarray(value, dtype=dtype)
            expected = (h, w) if shape == 2 else shape
            if value.shape != expected:
                raise DatasetError(f"{name} must have shape {expected}, got {value.shape}")
            fields[name] = value

        def write(group: h5py.Group) -> int:
            for name, value in fields.items():
                write_array(group, name, value, per_step=False)
            group.attrs.update({keys.CAMERA: camera, keys.TASK: task, keys.EPISODE: int(episode), keys.SEED: int(seed)})
            return 1

        index = self._num_samples
        append_group(self.path, sample_name(index), write)
        self._num_samples += 1
        return index

    def __enter__(self) -> KeypointSetWriter:
        return self

    def __exit__(self, *exc) -> None:
        pass


@dataclass
class KeypointSet:
    """A keypoint set in memory, N samples. Optional fields are ``None`` unless every sample has them."""

    images: np.ndarray  # (N, H, W, 3) uint8
    keypoints: np.ndarray  # (N, 2) float32 (u, v)
    cameras: list[str]
    tasks: list[str]
    episodes: np.ndarray  # (N,) int
    seeds: np.ndarray  # (N,) int
    depth: np.ndarray | None = None  # (N, H, W) float32
    region: np.ndarray | None = None  # (N, H, W) bool
    point_world: np.ndarray | None = None  # (N, 3)
    K: np.ndarray | None = None  # (N, 3, 3)
    T_world_cam: np.ndarray | None = None  # (N, 4, 4)

    def __len__(self) -> int:
        return len(self.images)

    @property
    def image_size(self) -> tuple[int, int]:
        """(W, H) of the images."""
        return self.images.shape[2], self.images.shape[1]


def keypoint_set_tasks(path: str | os.PathLike) -> list[str]:
    """The task names a keypoint-set file's samples were recorded on (each once; no image is read)."""
    with open_dataset(path, "keypoints") as f:
        data = f[keys.DATA]
        return list(
            dict.fromkeys(str(data[n].attrs.get(keys.TASK, "")) for n in data if n.startswith(keys.SAMPLE_PREFIX))
        )


def read_keypoint_set(path: str | os.PathLike) -> KeypointSet:
    """Load a keypoint-set file into memory.

    Raises:
        DatasetError: missing/unreadable file, no samples, or images of different sizes.
    """
    with open_dataset(path, "keypoints") as f:
        data = f[keys.DATA]
        names = sorted((n for n in data if n.startswith(keys.SAMPLE_PREFIX)), key=lambda n: int(n.split("_")[-1]))
        if not names:
            raise DatasetError(f"{path}: keypoint set has no samples")
        groups = [data[n] for n in names]
        images = [read_array(path, g, keys.IMAGE) for g in groups]
        points = [read_array(path, g, keys.KEYPOINT) for g in groups]
        shapes = {im.shape for im in images}
        if len(shapes) > 1:
            raise DatasetError(f"{path}: images have different shapes {sorted(shapes)}; write one size per file")
        optional = {
            name: np.stack([read_array(path, g, name) for g in groups]) if all(name in g for g in groups) else None
            for name in OPTIONAL_FIELDS
        }
        return KeypointSet(
            images=np.stack(images),
            keypoints=np.stack(points).astype(np.float32),
            cameras=[str(g.attrs.get(keys.CAMERA, "")) for g in groups],
            tasks=[str(g.attrs.get(keys.TASK, "")) for g in groups],
            episodes=np.array([int(g.attrs.get(keys.EPISODE, i)) for i, g in enumerate(groups)]),
            seeds=np.array([int(g.attrs.get(keys.SEED, -1)) for g in groups]),
            depth=optional[keys.DEPTH],
            region=optional[keys.REGION],
            point_world=optional[keys.POINT_WORLD],
            K=optional[keys.INTRINSICS],
            T_world_cam=optional[keys.T_WORLD_CAM],
        )
