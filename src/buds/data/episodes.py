"""Episode files in robomimic's HDF5 layout: writer and reader.

Layout (readable by robomimic)::

    data                      attrs: env_args (JSON of the environment's metadata), total (steps in all demos)
    data/demo_N               attrs: num_samples (+ any extra attrs given to ``end_episode``)
    data/demo_N/obs/<key>     (T, ...) one array per observation key, e.g. overhead_rgb (T, H, W, 3) uint8
    data/demo_N/actions       (T, A) float32
    data/demo_N/rewards       (T,) float32
    data/demo_N/dones         (T,) uint8 in {0, 1}
    mask/train, mask/valid    demo names (bytes), split by episode
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field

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
from buds.data.split import valid_episodes
from buds.errors import DatasetError


def demo_name(index: int) -> str:
    """``demo_<index>``, robomimic's group name of episode ``index``."""
    return f"{keys.DEMO_PREFIX}{index}"


def demo_sort_key(name: str) -> int:
    return int(name.split("_")[-1])


class EpisodeWriter:
    """Writes episodes one step at a time; every finished episode is on disk even if the process is killed.

    Steps of the episode in progress are buffered in memory; ``end_episode`` appends them as ``data/demo_N``
    (see :mod:`buds.data.h5append`). An existing file is appended to. As a context manager, a normal exit
    finishes a pending episode and an exception discards it.

    Example::

        with EpisodeWriter("demos.hdf5", env_meta={"env_name": "cut_vegetable"}) as writer:
            for _ in range(n_episodes):
                obs = env.reset()
                ...
                writer.add_step(obs, action, reward, done)
                writer.end_episode({"success": True})
    """

    def __init__(self, path: str | os.PathLike, env_meta: dict, *, valid_fraction: float = 0.1):
        """Args: path: HDF5 file (created if missing); env_meta: JSON-serialisable environment metadata,
        stored as ``data.attrs["env_args"]``; valid_fraction: share of episodes listed in ``mask/valid``."""
        self.path = os.fspath(path)
        self.valid_fraction = float(valid_fraction)
        if not os.path.exists(self.path):
            create_file(self.path, "episodes", {keys.ENV_ARGS: dumps_meta(env_meta)})
        self._num_episodes = open_for_append(self.path, "episodes", keys.DEMO_PREFIX)
        self._steps: list[tuple[dict[str, np.ndarray], np.ndarray, float, bool]] = []

    @property
    def num_episodes(self) -> int:
        """Episodes finished and on disk."""
        return self._num_episodes

    @property
    def pending_steps(self) -> int:
        """Steps buffered for the episode in progress."""
        return len(self._steps)

    def add_step(self, obs: dict[str, np.ndarray], action, reward: float = 0.0, done: bool = False) -> None:
        """Buffer one step: ``obs`` maps key -> array (images uint8 (H, W, 3)), ``action`` (A,)."""
        obs = {k: np.array(v, copy=True) for k, v in obs.items()}
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if self._steps:
            first_obs, first_action = self._steps[0][0], self._steps[0][1]
            if obs.keys() != first_obs.keys():
                raise DatasetError(
                    f"step {len(self._steps)}: obs keys {sorted(obs)} differ from the episode's {sorted(first_obs)}"
                )
            for k, v in obs.items():
                if v.shape != first_obs[k].shape or v.dtype != first_obs[k].dtype:
                    raise DatasetError(
                        f"step {len(self._steps)}: obs[{k!r}] is {v.dtype}{v.shape}, "
                        f"the episode started with {first_obs[k].dtype}{first_obs[k].shape}"
                    )
            if action.shape != first_action.shape:
                raise DatasetError(f"step {len(self._steps)}: action shape {action.shape} != {first_action.shape}")
        self._steps.append((obs, action, float(reward), bool(done)))

    def end_episode(self, extra_attrs: dict | None = None) -> int:
        """Write the buffered steps as the next ``demo_N`` and return N. ``extra_attrs`` become group attrs
        (non-scalar values are stored as JSON text)."""
        if not self._steps:
            raise DatasetError("end_episode() called with no steps; call add_step() first")
        steps, self._steps = self._steps, []
        index = self._num_episodes

        def write(group: h5py.Group) -> int:
            obs_group = group.create_group(keys.OBS)
            for k in steps[0][0]:
                write_array(obs_group, k, np.stack([s[0][k] for s in steps]))
            group.create_dataset(keys.ACTIONS, data=np.stack([s[1] for s in steps]))
            group.create_dataset(keys.REWARDS, data=np.array([s[2] for s in steps], dtype=np.float32))
            group.create_dataset(keys.DONES, data=np.array([s[3] for s in steps], dtype=np.uint8))
            group.attrs[keys.NUM_SAMPLES] = len(steps)
            for name, value in (extra_attrs or {}).items():
                is_scalar = isinstance(value, (bool, int, float, str, np.generic))
                group.attrs[name] = value if is_scalar else json.dumps(value)
            return len(steps)

        append_group(self.path, demo_name(index), write, after=self._write_masks)
        self._num_episodes += 1
        return index

    def discard_episode(self) -> None:
        """Drop the buffered steps of the episode in progress."""
        self._steps = []

    def _write_masks(self, f: h5py.File) -> None:
        names = sorted((n for n in f[keys.DATA] if n.startswith(keys.DEMO_PREFIX)), key=demo_sort_key)
        valid = valid_episodes(names, self.valid_fraction)
        mask = f.require_group(keys.MASK)
        for split, members in (
            (keys.TRAIN, [n for n in names if n not in valid]),
            (keys.VALID, sorted(valid)),
        ):
            if split in mask:
                del mask[split]
            mask.create_dataset(split, data=np.array(members, dtype="S"))

    def close(self) -> None:
        """Finish the pending episode, if any."""
        if self._steps:
            self.end_episode()

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        elif self._steps:
            warnings.warn(f"discarding unfinished episode of {len(self._steps)} steps", stacklevel=2)
            self.discard_episode()


@dataclass
class Episode:
    """One episode in memory: ``obs[key]`` (T, ...), ``actions`` (T, A), ``rewards`` (T,), ``dones`` (T,)."""

    name: str
    obs: dict[str, np.ndarray]
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    attrs: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)


def read_env_meta(path: str | os.PathLike) -> dict:
    """The environment metadata (``data.attrs["env_args"]``) of an episode file."""
    with open_dataset(path) as f:
        try:
            return json.loads(f[keys.DATA].attrs.get(keys.ENV_ARGS, "{}"))
        except (TypeError, ValueError) as exc:
            raise DatasetError(f"{path}: data: attribute env_args is not JSON ({exc})") from exc


def read_split(path: str | os.PathLike) -> tuple[list[str], list[str]]:
    """Demo names of ``mask/train`` and ``mask/valid`` (all demos train if the file has no masks)."""
    with open_dataset(path) as f:
        names = sorted((n for n in f[keys.DATA] if n.startswith(keys.DEMO_PREFIX)), key=demo_sort_key)
        if keys.MASK not in f:
            return names, []
        split = [
            [s.decode() for s in f[keys.MASK][k][()]] if k in f[keys.MASK] else [] for k in (keys.TRAIN, keys.VALID)
        ]
        return split[0], split[1]


def read_episodes(
    path: str | os.PathLike, obs_keys: list[str] | None = None, names: list[str] | None = None
) -> list[Episode]:
    """Load episodes (all, or ``names``) into memory, with all obs keys or only ``obs_keys``.

    Raises:
        DatasetError: the file is missing, not an episode file, or lacks a requested key.
    """
    with open_dataset(path) as f:
        data = f[keys.DATA]
        if names is None:
            names = sorted((n for n in data if n.startswith(keys.DEMO_PREFIX)), key=demo_sort_key)
        episodes = []
        for name in names:
            if name not in data:
                raise DatasetError(f"{path}: no group data/{name}")
            g = data[name]
            if keys.OBS not in g:
                raise DatasetError(f"{path}: data/{name}/obs: missing (incomplete file?); run `buds data validate`")
            wanted = list(g[keys.OBS]) if obs_keys is None else obs_keys
            missing = [k for k in wanted if k not in g[keys.OBS]]
            if missing:
                raise DatasetError(f"{path}: data/{name}/obs lacks {missing}; it has {sorted(g[keys.OBS])}")
            episodes.append(
                Episode(
                    name=name,
                    obs={k: read_array(path, g[keys.OBS], k) for k in wanted},
                    actions=read_array(path, g, keys.ACTIONS),
                    rewards=read_array(path, g, keys.REWARDS),
                    dones=read_array(path, g, keys.DONES),
                    attrs=dict(g.attrs),
                )
            )
        return episodes
