"""What the annotation tool labels and where its progress lives: image keypoints or a rollout's restabilize frame.

Two sources:

- ``images``: every ``*.png`` / ``*.jpg`` of a folder (a recorded-frames camera folder works: ``000000_rgb.png``
  with ``000000_depth.npy`` beside it); each image gets one clicked keypoint ``(u, v)`` (pixels, origin at the
  top-left pixel's corner) or is skipped. Saved as a keypoint set (:mod:`buds.data.keypoints`).
- ``episodes``: every ``demo_N`` of an episode file; each rollout gets the first frame from which the
  stabilizing point must move (``None``: never). Saved as a restab set (:mod:`buds.data.restab`): label 0 before
  that frame, 1 from it on, with every camera's images, and, where the recording has them, its ``ee_pose`` and
  the file's calibration and stabilizer arm (what f^r's point crops read).

Every label is written at once to ``<out>.progress.json`` (write-then-rename), so a reload, a crash or a second
session resumes where the first stopped; an existing output file without progress is read back instead.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from buds import keys
from buds.errors import ConfigError, DatasetError

MODES = ("images", "episodes")
KINDS = ("stabilizing", "grasp")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


@dataclass(frozen=True)
class AnnotateConfig:
    """Arguments of the annotation tool.

    Attributes:
        source: the images folder or the episode file.
        out: the keypoint-set or restab-set file to write.
        mode: ``images`` or ``episodes``.
        kind: ``stabilizing`` or ``grasp`` (images; stored as the samples' task metadata).
        camera: camera name of the images, or the episodes' camera shown (default: the first ``*_rgb``).
        task: task name stored with keypoint samples.
        host: address to bind (127.0.0.1: this machine only).
        port: port (0: any free one).
    """

    source: Path
    out: Path
    mode: str
    kind: str = "stabilizing"
    camera: str = ""
    task: str = "real"
    host: str = "127.0.0.1"
    port: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode={self.mode!r}; valid modes: {list(MODES)}")
        if self.kind not in KINDS:
            raise ConfigError(f"kind={self.kind!r}; valid kinds: {list(KINDS)}")
        if self.mode == "images" and not Path(self.source).is_dir():
            raise ConfigError(f"--images {self.source}: not a folder")
        if self.mode == "episodes" and not Path(self.source).is_file():
            raise ConfigError(f"--episodes {self.source}: no such file")


class AnnotationStore:
    """The items of a source, their labels, and the progress file.

    Attributes:
        items: item names (image file names, or ``demo_N``), in order.
        labels: item name -> ``[u, v]`` / ``None`` (skipped) for images, ``{"frame": k | None}`` for episodes.
        cursor: the item the page shows.
    """

    def __init__(self, config: AnnotateConfig):
        self.config = config
        self.root = Path(config.source).resolve()
        self.progress_path = Path(str(config.out) + ".progress.json")
        if config.mode == "images":
            self.items = sorted(p.name for p in self.root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self.items:
                raise ConfigError(f"{self.root}: no {'/'.join(IMAGE_SUFFIXES)} images to annotate")
            self.camera = config.camera or "overhead"
        else:
            from buds.data.episodes import read_split

            train, valid = read_split(config.source)
            self.items = sorted(train + valid, key=lambda n: int(n.split("_")[-1]))
            if not self.items:
                raise DatasetError(f"{config.source}: no demo_N episodes to annotate")
            self.cameras = self._episode_cameras()
            self.camera = config.camera or self.cameras[0]
            if self.camera not in self.cameras:
                raise ConfigError(f"--camera {self.camera!r}: the episodes have cameras {self.cameras}")
        self.labels: dict = {}
        self.cursor = 0
        self._frames_cache: dict[str, np.ndarray] = {}
        self._resume()

    # --- sources --------------------------------------------------------------------------------------
    def _episode_cameras(self) -> list[str]:
        from buds.data.h5append import open_dataset

        with open_dataset(self.config.source) as f:
            obs = f[keys.DATA][self.items[0]][keys.OBS]
            cams = [k[: -len("_" + keys.RGB)] for k in obs if k.endswith("_" + keys.RGB)]
        if not cams:
            raise DatasetError(f"{self.config.source}: episodes have no <camera>_rgb images")
        return cams

    def image_path(self, name: str) -> Path:
        """The file of image item ``name``; refuses anything that is not one of the items inside the folder.

        Raises:
            PermissionError: outside the folder, or not an item.
        """
        path = (self.root / name).resolve()
        if path.parent != self.root or name not in self.items:
            raise PermissionError(f"{name!r} is not an image of {self.root}")
        return path

    def depth_path(self, name: str) -> Path | None:
        """The depth file beside image ``name``: ``<stem>_depth.npy`` (``000000_rgb.png`` -> ``000000_depth.npy``,
        as in a recorded-frames folder; ``a.png`` -> ``a_depth.npy``), or ``None``."""
        stem = self.image_path(name).stem
        base = stem[: -len("_rgb")] if stem.endswith("_rgb") else stem
        path = self.root / f"{base}_depth.npy"
        return path if path.is_file() else None

    def image(self, name: str) -> np.ndarray:
        return iio.imread(self.image_path(name))[..., :3]

    def frames(self, demo: str, camera: str | None = None) -> np.ndarray:
        """(T, H, W, 3) uint8 images of ``camera`` in rollout ``demo``."""
        if demo not in self.items:
            raise PermissionError(f"{demo!r} is not an episode of {self.config.source}")
        camera = camera or self.camera
        key = f"{demo}/{camera}"
        if key not in self._frames_cache:
            from buds.data.h5append import open_dataset

            with open_dataset(self.config.source) as f:
                self._frames_cache[key] = f[keys.DATA][demo][keys.OBS][keys.image_key(camera)][()]
        return self._frames_cache[key]

    def length(self, demo: str) -> int:
        """Frames in rollout ``demo`` (read from the file's shape, not its data)."""
        from buds.data.h5append import open_dataset

        if not hasattr(self, "_lengths"):
            with open_dataset(self.config.source) as f:
                self._lengths = {
                    d: int(f[keys.DATA][d][keys.OBS][keys.image_key(self.camera)].shape[0]) for d in self.items
                }
        return self._lengths[demo]

    # --- labels ---------------------------------------------------------------------------------------
    def set_keypoint(self, name: str, uv: list[float] | None) -> None:
        """Label image ``name`` with pixel ``uv`` (``None``: skip it)."""
        self.image_path(name)
        if uv is not None:
            h, w = self.image(name).shape[:2]
            u, v = float(uv[0]), float(uv[1])
            if not (np.isfinite(u) and np.isfinite(v) and 0 <= u <= w and 0 <= v <= h):
                raise ValueError(f"keypoint ({u}, {v}) is outside the {w}x{h} image")
            uv = [u, v]
        self.labels[name] = uv
        self._write_progress()

    def set_restab_frame(self, demo: str, frame: int | None) -> None:
        """Label rollout ``demo``: restabilizing is needed from ``frame`` on (``None``: never)."""
        n = self.length(demo) if demo in self.items else len(self.frames(demo))
        if frame is not None and not 0 <= int(frame) < n:
            raise ValueError(f"frame {frame} outside 0..{n - 1} of {demo}")
        self.labels[demo] = {"frame": None if frame is None else int(frame)}
        self._write_progress()

    def set_cursor(self, index: int) -> None:
        self.cursor = int(np.clip(index, 0, len(self.items) - 1))
        self._write_progress()

    def state(self) -> dict:
        """What the page shows (JSON)."""
        return {
            "mode": self.config.mode,
            "kind": self.config.kind,
            "camera": self.camera,
            "items": self.items,
            "labels": self.labels,
            "cursor": self.cursor,
            "done": sum(1 for i in self.items if i in self.labels),
            "out": str(self.config.out),
            "lengths": None if self.config.mode == "images" else {d: self.length(d) for d in self.items},
        }

    # --- persistence ----------------------------------------------------------------------------------
    def _write_progress(self) -> None:
        record = {"mode": self.config.mode, "source": str(self.root), "labels": self.labels, "cursor": self.cursor}
        tmp = self.progress_path.with_name(self.progress_path.name + f".tmp{os.getpid()}")
        tmp.write_text(json.dumps(record))
        os.replace(tmp, self.progress_path)

    def _resume(self) -> None:
        if self.progress_path.is_file():
            record = json.loads(self.progress_path.read_text())
            if record.get("mode") != self.config.mode or record.get("source") != str(self.root):
                raise ConfigError(
                    f"{self.progress_path} holds progress for {record.get('mode')} {record.get('source')}, not "
                    f"{self.config.mode} {self.root}; choose another --out or remove it"
                )
            self.labels = {k: v for k, v in record["labels"].items() if k in self.items}
            self.cursor = int(record.get("cursor", 0))
        elif Path(self.config.out).is_file():
            self.labels = self._read_back()

    def _read_back(self) -> dict:
        """Labels of an output file written earlier (a half-done set without its progress file)."""
        if self.config.mode == "images":
            from buds.data.keypoints import read_keypoint_set

            ks = read_keypoint_set(self.config.out)
            return {
                self.items[int(e)]: [float(k[0]), float(k[1])]
                for e, k in zip(ks.episodes, ks.keypoints, strict=True)
                if 0 <= e < len(self.items)
            }
        from buds.data.restab import read_restab_set

        rs = read_restab_set(self.config.out)
        out = {}
        for e in np.unique(rs.episodes):
            lab = rs.labels[rs.episodes == e]
            ones = np.flatnonzero(lab == 1)
            if 0 <= int(e) < len(self.items):
                out[self.items[int(e)]] = {"frame": int(ones[0]) if len(ones) else None}
        return out

    def save(self) -> int:
        """Write every labelled item to ``out`` (write-then-rename; skipped images are left out); returns the
        number of samples or rollouts written.

        Raises:
            DatasetError: nothing labelled yet.
        """
        out = Path(self.config.out)
        tmp = out.with_name(out.name + f".tmp{os.getpid()}.hdf5")
        if tmp.exists():
            tmp.unlink()
        n = self._save_images(tmp) if self.config.mode == "images" else self._save_episodes(tmp)
        os.replace(tmp, out)
        return n

    def _save_images(self, path: Path) -> int:
        from buds.data.keypoints import KeypointSetWriter

        labelled = [(i, n) for i, n in enumerate(self.items) if self.labels.get(n) is not None]
        if not labelled:
            raise DatasetError("no image has a keypoint yet; click one before saving")
        writer = KeypointSetWriter(path, meta={"source": str(self.root), "kind": self.config.kind})
        for index, name in labelled:
            depth_path = self.depth_path(name)
            depth = None if depth_path is None else np.load(depth_path)
            writer.add(
                self.image(name),
                self.labels[name],
                camera=self.camera,
                task=self.config.task,
                episode=index,
                depth=depth,
            )
        return len(labelled)

    def poses(self, demo: str) -> np.ndarray | None:
        """(T, 14) both arms' TCP poses in rollout ``demo`` (``obs/ee_pose``), or ``None`` where it has none."""
        from buds.data.h5append import open_dataset

        with open_dataset(self.config.source) as f:
            obs = f[keys.DATA][demo][keys.OBS]
            return obs[keys.EE_POSE][()] if keys.EE_POSE in obs else None

    def _save_episodes(self, path: Path) -> int:
        from buds.data.episodes import read_env_meta
        from buds.data.restab import CALIBRATION, STABILIZER_ARM, RestabSetWriter

        labelled = [(i, d) for i, d in enumerate(self.items) if d in self.labels]
        if not labelled:
            raise DatasetError("no rollout has a restabilize frame (or 'never') yet; mark one before saving")
        # A recording's calibration and stabilizer arm (buds run-real --record, buds teleop) and its poses travel
        # into the restab set, so that f^r can be trained with point crops on it.
        meta = read_env_meta(self.config.source)
        poses = {d: self.poses(d) for _, d in labelled}
        if any(p is None for p in poses.values()):
            poses = dict.fromkeys(poses)
        writer = RestabSetWriter(
            path,
            self.cameras,
            meta={"source": str(self.config.source)},
            calibration=meta.get(CALIBRATION),
            stabilizer_arm=meta.get(STABILIZER_ARM),
        )
        for index, demo in labelled:
            frame = self.labels[demo]["frame"]
            images = {c: self.frames(demo, c) for c in self.cameras}
            for t in range(len(images[self.camera])):
                label = int(frame is not None and t >= frame)
                pose = None if poses[demo] is None else poses[demo][t]
                writer.add_step({c: images[c][t] for c in self.cameras}, label, step=t, ee_pose=pose)
            writer.end_episode(episode=index)
        return len(labelled)
