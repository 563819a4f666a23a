"""Recorded frames: a folder a camera's frames are replayed from, at their recorded rate, on the loop's clock.

Layout (one sub-folder per camera)::

    FRAMES/<camera>/camera.json        {"K": 3x3, "width": W, "height": H, "fps": F}
    FRAMES/<camera>/000000_rgb.png     (H, W, 3) uint8
    FRAMES/<camera>/000000_depth.npy   (H, W) float32 metres, 0 = invalid

:func:`write_frame` and :func:`write_camera_json` make one (from a RealSense, or from the simulator in tests).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from buds.errors import ConfigError
from buds.real.cameras import Frame
from buds.real.clock import Clock


def write_camera_json(
    folder: str | os.PathLike, camera: str, K: np.ndarray, width: int, height: int, fps: float
) -> Path:
    """Write ``<folder>/<camera>/camera.json``."""
    d = Path(folder) / camera
    d.mkdir(parents=True, exist_ok=True)
    path = d / "camera.json"
    path.write_text(json.dumps({"K": np.asarray(K).tolist(), "width": int(width), "height": int(height), "fps": fps}))
    return path


def write_frame(folder: str | os.PathLike, camera: str, index: int, rgb: np.ndarray, depth_m: np.ndarray) -> None:
    """Write frame ``index`` of ``camera`` (RGB PNG and depth ``.npy``)."""
    d = Path(folder) / camera
    d.mkdir(parents=True, exist_ok=True)
    iio.imwrite(d / f"{index:06d}_rgb.png", np.asarray(rgb, np.uint8))
    np.save(d / f"{index:06d}_depth.npy", np.asarray(depth_m, np.float32))


class RecordedCamera:
    """Replays ``<folder>/<name>/`` in real time on ``clock`` (frame i is due ``i / fps`` s after ``start``).

    Args:
        folder: the frames folder.
        name: camera name (sub-folder).
        clock: the loop's clock.
        loop: start over after the last frame; ``False``: the camera stops delivering after it (its last frame
            then ages, as a stalled real camera's would).

    Raises:
        ConfigError: missing folder, ``camera.json`` or frames.
    """

    def __init__(self, folder: str | os.PathLike, name: str, clock: Clock, loop: bool = True):
        self.name, self.clock, self.loop = name, clock, loop
        self.dir = Path(folder) / name
        meta_path = self.dir / "camera.json"
        if not meta_path.is_file():
            raise ConfigError(f"{meta_path}: missing; a recorded-frames folder needs <camera>/camera.json")
        meta = json.loads(meta_path.read_text())
        self.K, self.width, self.height = np.asarray(meta["K"], float), int(meta["width"]), int(meta["height"])
        self.fps = float(meta.get("fps", 10.0))
        self.files = sorted(self.dir.glob("*_rgb.png"))
        if not self.files:
            raise ConfigError(f"{self.dir}: no *_rgb.png frames")
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._t0: float | None = None

    def start(self) -> None:
        self._t0 = self.clock.now()

    def _load(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        if i not in self._cache:
            rgb = iio.imread(self.files[i])[..., :3]
            depth_path = self.files[i].with_name(self.files[i].name.replace("_rgb.png", "_depth.npy"))
            depth = (
                np.load(depth_path).astype(np.float32) if depth_path.is_file() else np.zeros(rgb.shape[:2], np.float32)
            )
            self._cache[i] = (rgb, depth)
        return self._cache[i]

    def latest(self) -> Frame | None:
        if self._t0 is None:
            return None
        due = int((self.clock.now() - self._t0) * self.fps + 1e-9)
        n = len(self.files)
        if self.loop:
            index = due
        else:
            index = min(due, n - 1)
        rgb, depth = self._load(index % n)
        return Frame(rgb, depth, self._t0 + index / self.fps, index)

    def intrinsics(self) -> tuple[np.ndarray, int, int]:
        return self.K.copy(), self.width, self.height

    def stop(self) -> None:
        self._t0 = None
