"""The camera interface of the real-robot path: a source of timestamped RGB-D frames with device intrinsics.

Backends: :class:`~buds.real.realsense.RealSenseCamera` (pyrealsense2) and
:class:`~buds.real.recorded.RecordedCamera` (a frames folder, for dry runs and tests). Extrinsics come from
the calibration file (:mod:`buds.real.calibration_file`), not from the camera.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame.

    Attributes:
        rgb: (H, W, 3) uint8.
        depth_m: (H, W) float32 metres, aligned to ``rgb``, 0 = invalid.
        stamp_s: when it was captured, on the loop's clock.
        index: frame counter of the source.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    stamp_s: float
    index: int


class CameraSource(Protocol):
    """A camera the loop polls: ``latest()`` never blocks and returns the newest frame (or ``None`` before the
    first). A camera that stops delivering keeps returning its last frame, whose ``stamp_s`` then ages."""

    name: str

    def start(self) -> None: ...

    def latest(self) -> Frame | None: ...

    def intrinsics(self) -> tuple[np.ndarray, int, int]:
        """``K`` (3, 3) in this project's pixel convention (origin at the top-left pixel's corner), width, height."""

    def stop(self) -> None: ...
