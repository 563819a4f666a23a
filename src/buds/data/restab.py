"""Restabilize sets: images of the task's cameras labelled 0 (keep holding) / 1 (a new point is needed).

Layout::

    data/episode_N/<camera>_rgb   (T, H, W, 3) uint8, one dataset per camera
    data/episode_N/label          (T,) uint8 in {0, 1}
    data/episode_N/step           (T,) int64, step index within the rollout
    data/episode_N/ee_pose        (T, 14) float32, both arms' TCP poses (optional: sets since the fourteenth pass)
    attrs of episode_N: episode (rollout index), num_samples
    attrs of data: cameras (JSON list), calibration (JSON {camera: CameraInfo.to_dict()}, the static cameras),
        stabilizer_arm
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

CALIBRATION, STABILIZER_ARM = "calibration", "stabilizer_arm"  # attributes of ``data``


def restab_source_meta(env_name: str, calibration: dict, stabilizer_arm: str, **extra) -> dict:
    """The ``env_args`` of an episode file recorded by hand or on the cell (``buds teleop``, ``buds run-real
    --record``): besides ``env_name`` and ``extra``, each static camera's calibration (``CameraInfo.to_dict()``)
    and the stabilizer arm, which ``buds annotate --episodes`` carries into a restab set for f^r's point crops."""
    return {"env_name": env_name, CALIBRATION: calibration, STABILIZER_ARM: stabilizer_arm, **extra}


class RestabSetWriter:
    """Buffers one rollout's labelled images and appends it as ``data/episode_N`` on ``end_episode``."""

    def __init__(
        self,
        path: str | os.PathLike,
        cameras: tuple[str, ...] | list[str],
        meta: dict | None = None,
        calibration: dict[str, dict] | None = None,
        stabilizer_arm: str | None = None,
    ):
        """Args: path: HDF5 file (created or appended to); cameras: names whose images each step carries;
        calibration: ``CameraInfo.to_dict()`` of the static cameras; stabilizer_arm: the arm that holds."""
        self.path = os.fspath(path)
        self.cameras = tuple(cameras)
        if not os.path.exists(self.path):
            attrs = {keys.ENV_ARGS: dumps_meta(meta or {}), "cameras": dumps_meta(list(self.cameras))}
            if calibration:
                attrs[CALIBRATION] = dumps_meta(calibration)
            if stabilizer_arm:
                attrs[STABILIZER_ARM] = stabilizer_arm
            create_file(self.path, "restab", attrs)
        self._num_episodes = open_for_append(self.path, "restab", keys.EPISODE_PREFIX)
        self._steps: list[tuple[dict[str, np.ndarray], int, int, np.ndarray | None]] = []

    @property
    def num_episodes(self) -> int:
        return self._num_episodes

    def add_step(
        self, images: dict[str, np.ndarray], label: int, step: int | None = None, ee_pose: np.ndarray | None = None
    ) -> None:
        """Buffer one labelled step: ``images[camera]`` (H, W, 3) uint8 for every camera; ``label`` 0 or 1;
        ``ee_pose`` (14,), both arms' TCP poses, on every step of a rollout or on none."""
        missing = [c for c in self.cameras if c not in images]
        if missing:
            raise DatasetError(f"images lack cameras {missing}; expected {list(self.cameras)}")
        if label not in (0, 1):
            raise DatasetError(f"label must be 0 or 1, got {label!r}")
        for cam in self.cameras:
            im = images[cam]
            if im.ndim != 3 or im.shape[2] != 3 or im.dtype != np.uint8:
                raise DatasetError(f"images[{cam!r}] must be uint8 (H, W, 3), got {im.dtype}{im.shape}")
        if ee_pose is not None:
            ee_pose = np.asarray(ee_pose, np.float32)
            if ee_pose.shape != (14,) or not np.all(np.isfinite(ee_pose)):
                raise DatasetError(f"ee_pose must be 14 finite floats, got {ee_pose.shape}")
        if self._steps and (self._steps[0][3] is None) != (ee_pose is None):
            raise DatasetError("give ee_pose on every step of a rollout or on none")
        step = len(self._steps) if step is None else int(step)
        self._steps.append(({c: np.array(images[c]) for c in self.cameras}, int(label), step, ee_pose))

    def end_episode(self, episode: int | None = None) -> int:
        """Write the buffered rollout; ``episode`` is its rollout index (defaults to the file's count)."""
        if not self._steps:
            raise DatasetError("end_episode() called with no steps; call add_step() first")
        steps, self._steps = self._steps, []
        index = self._num_episodes

        def write(group: h5py.Group) -> int:
            for cam in self.cameras:
                write_array(group, keys.image_key(cam), np.stack([s[0][cam] for s in steps]))
            group.create_dataset(keys.LABEL, data=np.array([s[1] for s in steps], dtype=np.uint8))
            group.create_dataset(keys.STEP, data=np.array([s[2] for s in steps], dtype=np.int64))
            if steps[0][3] is not None:
                group.create_dataset(keys.EE_POSE, data=np.stack([s[3] for s in steps]))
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
    ee_pose: np.ndarray | None = None  # (N, 14) float32 where every rollout recorded it
    calibration: dict | None = None  # camera -> CameraInfo.to_dict(), the static cameras
    stabilizer_arm: str | None = None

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
        labels, episodes, steps, poses = [], [], [], []
        for name in names:
            g = data[name]
            for cam in cameras:
                if keys.image_key(cam) not in g:
                    raise DatasetError(f"{path}: data/{name} has no {keys.image_key(cam)}; it has {sorted(g)}")
                images[cam].append(read_array(path, g, keys.image_key(cam)))
            labels.append(read_array(path, g, keys.LABEL))
            steps.append(read_array(path, g, keys.STEP))
            poses.append(read_array(path, g, keys.EE_POSE) if keys.EE_POSE in g else None)
            episodes.append(np.full(len(labels[-1]), int(g.attrs.get(keys.EPISODE, len(episodes)))))
        return RestabSet(
            images={c: np.concatenate(v) for c, v in images.items()},
            labels=np.concatenate(labels),
            episodes=np.concatenate(episodes),
            steps=np.concatenate(steps),
            ee_pose=None if any(p is None for p in poses) else np.concatenate(poses).astype(np.float32),
            calibration=json.loads(data.attrs[CALIBRATION]) if CALIBRATION in data.attrs else None,
            stabilizer_arm=data.attrs.get(STABILIZER_ARM),
        )


UNION_SAME = ("cameras", CALIBRATION, STABILIZER_ARM)  # data attributes every part of a union must share


def write_restab_union(sources: list[str | os.PathLike], dst: str | os.PathLike) -> int:
    """Write a new restab set ``dst`` holding every rollout of ``sources``, in order (f^r's scripted rollouts
    and those of the learned π^a, :attr:`buds.taskspec.TaskSpec.restab_actor_rollouts`); returns its rollouts.

    The data attributes are the first source's, plus ``union_of`` (each source's file name and rollout count).
    The file appears whole or not at all (written under a temporary name, then renamed).

    Raises:
        DatasetError: a source is not a restab set, or differs from the first in cameras, calibration or
            stabilizer arm (its images would not be those of one camera set-up).
    """
    import json

    dst = os.fspath(dst)
    tmp = f"{dst}.tmp{os.getpid()}"
    parts = []
    try:
        with h5py.File(tmp, "w") as out:
            index = 0
            for k, src in enumerate(sources):
                with open_dataset(src, "restab") as f:
                    data = f[keys.DATA]
                    if k == 0:
                        for name, value in f.attrs.items():
                            out.attrs[name] = value
                        target = out.create_group(keys.DATA)
                        for name, value in data.attrs.items():
                            target.attrs[name] = value
                        first = {a: data.attrs.get(a) for a in UNION_SAME}
                    differs = [a for a in UNION_SAME if data.attrs.get(a) != first[a]]
                    if differs:
                        raise DatasetError(
                            f"{src}: its {', '.join(differs)} differ from {sources[0]}'s; a union of restab sets "
                            f"needs one camera set-up: collect both with the same task, cameras and image size"
                        )
                    names = sorted(
                        (n for n in data if n.startswith(keys.EPISODE_PREFIX)), key=lambda n: int(n.split("_")[-1])
                    )
                    for name in names:
                        f.copy(data[name], target, name=f"{keys.EPISODE_PREFIX}{index}")
                        index += 1
                    parts.append({"file": os.path.basename(os.fspath(src)), "rollouts": len(names)})
            target.attrs[keys.TOTAL] = sum(int(target[n].attrs.get(keys.NUM_SAMPLES, 0)) for n in target)
            target.attrs["union_of"] = json.dumps(parts)
        os.replace(tmp, dst)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return index
