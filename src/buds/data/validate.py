"""``buds data validate``: check a dataset file's structure, shapes, dtypes, values and label ranges.

Every problem is reported with its location (``data/demo_3/actions``), not just the first one.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass

import h5py
import numpy as np

from buds import keys
from buds.data.h5append import INCOMPLETE_PREFIX
from buds.errors import DatasetError


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a file: where (an HDF5 path, or the file) and what."""

    location: str
    message: str

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


def validate(path: str | os.PathLike) -> list[Problem]:
    """All problems found in the dataset file at ``path`` (an empty list means it is valid)."""
    path = os.fspath(path)
    if not os.path.exists(path):
        return [Problem(path, "no such file")]
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        return [Problem(path, f"cannot be opened as HDF5 (truncated or not HDF5?): {exc}")]
    with f:
        checker = _Checker()
        try:
            checker.file(f)
        except (OSError, RuntimeError, KeyError) as exc:  # damage deep in the file
            checker.add(path, f"unreadable part of the file (truncated?): {exc}")
        return checker.problems


def require_valid(path: str | os.PathLike, shown: int = 5) -> None:
    """Raise unless ``path`` passes :func:`validate`: what training and other readers call before using a file.

    Raises:
        DatasetError: ``file: location: problem`` for the first ``shown`` problems, and how many there are.
    """
    problems = validate(path)
    if len(problems) == 1 and problems[0].location == os.fspath(path):  # the file itself: missing, not HDF5
        raise DatasetError(str(problems[0]))
    if problems:
        listed = "; ".join(str(p) for p in problems[:shown])
        more = f" (and {len(problems) - shown} more)" if len(problems) > shown else ""
        raise DatasetError(
            f"{os.fspath(path)}: {len(problems)} problem(s): {listed}{more}; see `buds data validate {os.fspath(path)}`"
        )


class _Checker:
    def __init__(self) -> None:
        self.problems: list[Problem] = []
        self._digests: dict[bytes, str] = {}  # content -> first unit holding it

    def unique(self, arrays: list[np.ndarray | None], where: str) -> None:
        """Flag a unit (demo, sample, rollout) whose arrays are byte-identical to an earlier one's: recorded twice."""
        h = hashlib.sha256()
        for a in arrays:
            if a is not None:
                h.update(np.ascontiguousarray(a).tobytes())
        first = self._digests.setdefault(h.digest(), where)
        if first != where:
            self.add(where, f"byte-identical to {first}: the same data recorded twice (a collection rerun?)")

    def add(self, location: str, message: str) -> None:
        self.problems.append(Problem(location, message))

    def file(self, f: h5py.File) -> None:
        if keys.DATA not in f:
            self.add("/", "no 'data' group")
            return
        kind = f.attrs.get(keys.FILE_KIND, "episodes")
        data = f[keys.DATA]
        for name in data:
            if name.startswith(INCOMPLETE_PREFIX):
                self.add(
                    f"data/{name}",
                    "incomplete group left by an interrupted write (the next writer removes it)",
                )
        if kind == "episodes":
            self.episodes(f, data)
        elif kind == "keypoints":
            self.keypoints(data)
        elif kind == "restab":
            self.restab(data)
        else:
            self.add("/", f"attribute {keys.FILE_KIND}={kind!r} is not one of {keys.FILE_KINDS}")

    def dataset(self, group: h5py.Group, name: str, where: str) -> np.ndarray | None:
        loc = f"{where}/{name}"
        if name not in group:
            self.add(loc, "missing")
            return None
        try:
            return group[name][()]
        except (OSError, RuntimeError) as exc:
            self.add(loc, f"unreadable (truncated?): {exc}")
            return None

    def finite(self, value: np.ndarray, loc: str) -> None:
        if np.issubdtype(value.dtype, np.floating) and not np.isfinite(value).all():
            bad = np.argwhere(~np.isfinite(value))
            self.add(loc, f"{len(bad)} non-finite values (first at index {tuple(int(i) for i in bad[0])})")

    def image(self, value: np.ndarray, loc: str, leading: int) -> None:
        if value.dtype != np.uint8:
            self.add(loc, f"dtype {value.dtype}, expected uint8 images")
        if value.ndim != leading + 3 or value.shape[-1] != 3:
            self.add(loc, f"shape {value.shape}, expected {'(T, ' if leading else '('}H, W, 3)")
        elif min(value.shape[leading : leading + 2]) < 1:
            self.add(loc, f"empty images of {value.shape[leading + 1]}x{value.shape[leading]} pixels")

    def episodes(self, f: h5py.File, data: h5py.Group) -> None:
        env_args = data.attrs.get(keys.ENV_ARGS)
        if env_args is None:
            self.add("data", "attribute env_args missing")
        else:
            try:
                json.loads(env_args)
            except (TypeError, ValueError):
                self.add("data", "attribute env_args is not JSON")
        demos = [n for n in data if n.startswith(keys.DEMO_PREFIX)]
        if not demos:
            self.add("data", "no demo_N groups")
        total = 0
        for name in demos:
            total += self.demo(data[name], f"data/{name}")
        if int(data.attrs.get(keys.TOTAL, -1)) != total:
            self.add("data", f"attribute total={data.attrs.get(keys.TOTAL)} but the demos hold {total} samples")
        if keys.MASK in f:
            seen: dict[str, str] = {}
            for split in f[keys.MASK]:
                for raw in f[keys.MASK][split][()]:
                    name = raw.decode() if isinstance(raw, bytes) else str(raw)
                    if name not in data:
                        self.add(f"mask/{split}", f"lists {name}, which is not in data")
                    if name in seen and seen[name] != split:
                        self.add(f"mask/{split}", f"{name} is also in mask/{seen[name]}")
                    seen[name] = split

    def demo(self, g: h5py.Group, where: str) -> int:
        n = g.attrs.get(keys.NUM_SAMPLES)
        if n is None:
            self.add(where, "attribute num_samples missing")
        n = None if n is None else int(n)
        actions = self.dataset(g, keys.ACTIONS, where)
        if actions is not None:
            loc = f"{where}/{keys.ACTIONS}"
            if not np.issubdtype(actions.dtype, np.floating):
                self.add(loc, f"dtype {actions.dtype}, expected float32 or float64")
            if actions.ndim != 2:
                self.add(loc, f"shape {actions.shape}, expected (T, A)")
            self.finite(actions, loc)
        rewards = self.dataset(g, keys.REWARDS, where)
        if rewards is not None:
            self.finite(rewards, f"{where}/{keys.REWARDS}")
        dones = self.dataset(g, keys.DONES, where)
        if dones is not None and not np.isin(dones, (0, 1)).all():
            self.add(f"{where}/{keys.DONES}", "values outside {0, 1}")
        lengths = {keys.ACTIONS: actions, keys.REWARDS: rewards, keys.DONES: dones}
        if keys.OBS not in g:
            self.add(f"{where}/obs", "missing")
        else:
            for k in g[keys.OBS]:
                value = self.dataset(g[keys.OBS], k, f"{where}/obs")
                if value is None:
                    continue
                loc = f"{where}/obs/{k}"
                lengths[f"obs/{k}"] = value
                if k.endswith(("_" + keys.RGB, "_image")):
                    self.image(value, loc, leading=1)
                elif k.endswith("_" + keys.DEPTH) and value.dtype != np.float32:
                    self.add(loc, f"dtype {value.dtype}, expected float32 metres")
                self.finite(value, loc)
        for name, value in lengths.items():
            if value is not None and n is not None and len(value) != n:
                self.add(f"{where}/{name}", f"length {len(value)} but num_samples={n}")
        self.unique([lengths[k] for k in sorted(lengths)], where)
        return n or 0

    def keypoints(self, data: h5py.Group) -> None:
        samples = [n for n in data if n.startswith(keys.SAMPLE_PREFIX)]
        if not samples:
            self.add("data", "no sample_N groups")
        total = 0
        for name in samples:
            where, g = f"data/{name}", data[name]
            total += 1
            image = self.dataset(g, keys.IMAGE, where)
            hw = None
            if image is not None:
                self.image(image, f"{where}/{keys.IMAGE}", leading=0)
                hw = image.shape[:2] if image.ndim == 3 else None
            kp = self.dataset(g, keys.KEYPOINT, where)
            self.unique([image, kp], where)
            if kp is not None:
                loc = f"{where}/{keys.KEYPOINT}"
                if kp.shape != (2,):
                    self.add(loc, f"shape {kp.shape}, expected (2,)")
                elif not np.isfinite(kp).all():
                    self.add(loc, f"non-finite keypoint {kp.tolist()}")
                elif hw is not None and not (0 <= kp[0] <= hw[1] and 0 <= kp[1] <= hw[0]):
                    self.add(loc, f"keypoint (u, v)={tuple(kp.tolist())} outside the {hw[1]}x{hw[0]} image")
            for field, shape in (
                (keys.DEPTH, hw),
                (keys.REGION, hw),
                (keys.POINT_WORLD, (3,)),
                (keys.INTRINSICS, (3, 3)),
                (keys.T_WORLD_CAM, (4, 4)),
            ):
                if field not in g:
                    continue
                value = self.dataset(g, field, where)
                if value is None:
                    continue
                loc = f"{where}/{field}"
                if shape is not None and value.shape != tuple(shape):
                    self.add(loc, f"shape {value.shape}, expected {tuple(shape)}")
                if field == keys.REGION and value.dtype != bool:
                    self.add(loc, f"dtype {value.dtype}, expected bool")
                elif field != keys.REGION:
                    self.finite(value, loc)
                if field == keys.DEPTH and (np.nan_to_num(value) < 0).any():
                    self.add(loc, "negative depth values (0 marks invalid)")
        if int(data.attrs.get(keys.TOTAL, -1)) != total:
            self.add("data", f"attribute total={data.attrs.get(keys.TOTAL)} but there are {total} samples")

    def restab(self, data: h5py.Group) -> None:
        cameras = json.loads(data.attrs.get("cameras", "[]"))
        episodes = [n for n in data if n.startswith(keys.EPISODE_PREFIX)]
        if not episodes:
            self.add("data", "no episode_N groups")
        for name in episodes:
            where, g = f"data/{name}", data[name]
            label = self.dataset(g, keys.LABEL, where)
            if label is not None and not np.isin(label, (0, 1)).all():
                self.add(
                    f"{where}/{keys.LABEL}",
                    f"labels outside {{0, 1}}: {sorted(set(np.unique(label).tolist()))}",
                )
            n = None if label is None else len(label)
            for cam in cameras:
                image = self.dataset(g, keys.image_key(cam), where)
                if image is not None:
                    self.image(image, f"{where}/{keys.image_key(cam)}", leading=1)
                    if n is not None and len(image) != n:
                        self.add(f"{where}/{keys.image_key(cam)}", f"length {len(image)} but {n} labels")
            step = self.dataset(g, keys.STEP, where)
            if step is not None and n is not None and len(step) != n:
                self.add(f"{where}/{keys.STEP}", f"length {len(step)} but {n} labels")
            if keys.EE_POSE in g:
                pose = self.dataset(g, keys.EE_POSE, where)
                if pose is not None and (pose.shape != (n, 14) or not np.isfinite(pose).all()):
                    self.add(f"{where}/{keys.EE_POSE}", f"shape {pose.shape} or non-finite; need ({n}, 14) finite")
