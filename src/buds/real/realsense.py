"""An Intel RealSense RGB-D camera through ``pyrealsense2`` (``pip install 'buds[real]'``, imported on start).

Depth is aligned to colour (``rs.align``) and scaled to metres with the device's depth scale; intrinsics come
from the colour stream. librealsense puts integer pixel coordinates at pixel *centres*; this project puts the
origin at the top-left pixel's *corner* (docs/architecture.md, Conventions), so the principal point moves by half a pixel.
"""

from __future__ import annotations

import numpy as np

from buds.errors import BudsError
from buds.real.cameras import Frame
from buds.real.clock import Clock
from buds.real.config import CameraConfig


class RealSenseCamera:
    """One RealSense, polled without blocking.

    Args:
        name: camera name (observation key prefix).
        config: serial, size and rate.
        clock: the loop's clock; a frame is stamped when it arrives.
    """

    def __init__(self, name: str, config: CameraConfig, clock: Clock):
        self.name, self.config, self.clock = name, config, clock
        self._pipe = self._align = None
        self._scale = 0.001
        self._K: np.ndarray | None = None
        self._last: Frame | None = None
        self._count = 0

    def start(self) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError as exc:
            raise BudsError(
                "pyrealsense2 is not installed; install the real-robot extra: pip install 'buds[real]'"
            ) from exc
        c = self.config
        cfg = rs.config()
        if c.serial:
            cfg.enable_device(c.serial)
        cfg.enable_stream(rs.stream.color, c.width, c.height, rs.format.rgb8, c.fps)
        cfg.enable_stream(rs.stream.depth, c.width, c.height, rs.format.z16, c.fps)
        self._pipe = rs.pipeline()
        try:
            profile = self._pipe.start(cfg)
        except RuntimeError as exc:
            raise BudsError(f"camera {self.name!r} (serial {c.serial or 'any'}): cannot start ({exc})") from exc
        self._scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        self._align = rs.align(rs.stream.color)
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self._K = np.array([[intr.fx, 0.0, intr.ppx + 0.5], [0.0, intr.fy, intr.ppy + 0.5], [0.0, 0.0, 1.0]])

    def latest(self) -> Frame | None:
        frames = self._pipe.poll_for_frames()
        if frames:
            aligned = self._align.process(frames)
            color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
            if color and depth:
                rgb = np.asanyarray(color.get_data()).copy()
                depth_m = np.asanyarray(depth.get_data()).astype(np.float32) * self._scale
                self._count += 1
                self._last = Frame(rgb, depth_m, self.clock.now(), self._count)
        return self._last

    def intrinsics(self) -> tuple[np.ndarray, int, int]:
        if self._K is None:
            raise BudsError(f"camera {self.name!r}: start() it before asking for intrinsics")
        return self._K.copy(), self.config.width, self.config.height

    def stop(self) -> None:
        if self._pipe is not None:
            self._pipe.stop()
            self._pipe = None
