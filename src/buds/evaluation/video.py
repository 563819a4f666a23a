"""Rollout videos: one camera (side by default) per control step, upscaled, with the stabilizing keypoint
(projected into that camera), the loop's state and restabilize events drawn on; mp4 via imageio (ffmpeg).

Drawing uses Pillow (a matplotlib dependency), not OpenCV.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from PIL import Image, ImageDraw

from buds.keys import image_key
from buds.sim.env import BudsEnv

RESTAB_COLOUR = (230, 40, 40)
KEYPOINT_COLOUR = (40, 230, 60)
TEXT_COLOUR = (255, 255, 255)


class RolloutVideo:
    """An observer (``(obs, action14, info)``) that records frames; ``close()`` writes the mp4.

    Args:
        path: output ``.mp4``.
        env: the environment (for cameras not in the observation and for projecting the keypoint).
        camera: the camera to record.
        scale: integer upscaling of the env's image size.
        fps: frames per second (10 = real time at 10 Hz control).
    """

    def __init__(self, path: str | Path, env: BudsEnv, camera: str = "side", scale: int = 4, fps: int = 10):
        self.path, self.env, self.camera = Path(path), env, camera
        self.scale, self.fps = max(1, int(scale)), int(fps)
        self.loop = None  # a StabilizeActLoop, attached by the runner: state, hold_point, last_restab
        self.frames: list[np.ndarray] = []
        self._restab_flash = 0

    def attach(self, loop) -> None:
        self.loop = loop

    def __call__(self, obs: dict, action14: np.ndarray, info: dict) -> None:
        self.frames.append(self.frame(obs, info))

    def frame(self, obs: dict, info: dict | None = None) -> np.ndarray:
        """One annotated frame (H·scale, W·scale, 3) uint8."""
        rgb = obs.get(image_key(self.camera))
        if rgb is None:
            rgb, _ = self.env.render_camera(self.camera, depth=False)
        s = self.scale
        img = Image.fromarray(np.repeat(np.repeat(rgb, s, axis=0), s, axis=1))
        draw = ImageDraw.Draw(img)
        loop = self.loop
        point = None if loop is None else loop.hold_point
        if point is not None:
            uv, z = self.env.camera(self.camera).project(np.asarray(point, float)[None])
            if z[0] > 0:
                u, v, r = uv[0, 0] * s, uv[0, 1] * s, 2 * s
                draw.ellipse((u - r, v - r, u + r, v + r), outline=KEYPOINT_COLOUR, width=max(1, s // 2))
                draw.line((u - 2 * r, v, u + 2 * r, v), fill=KEYPOINT_COLOUR, width=1)
                draw.line((u, v - 2 * r, u, v + 2 * r), fill=KEYPOINT_COLOUR, width=1)
        state = "" if loop is None else loop.state.value
        if loop is not None and loop.last_restab:
            self._restab_flash = 5
        progress = (info or {}).get("progress")
        text = f"step {self.env.steps}  {state}" + (f"  progress {progress:.2f}" if progress is not None else "")
        draw.rectangle((0, 0, img.width, 12 + s), fill=(0, 0, 0))
        draw.text((4, 2), text, fill=TEXT_COLOUR)
        if self._restab_flash > 0:
            self._restab_flash -= 1
            draw.rectangle((0, 0, img.width - 1, img.height - 1), outline=RESTAB_COLOUR, width=2 * s)
            draw.text((4, img.height - 14), "RESTABILIZE", fill=RESTAB_COLOUR)
        return np.asarray(img)

    def close(self) -> Path | None:
        """Write the mp4 (nothing when no frame was recorded); returns its path."""
        if not self.frames:
            return None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with imageio.get_writer(self.path, fps=self.fps, codec="libx264", macro_block_size=1) as writer:
            for f in self.frames:
                writer.append_data(f)
        self.frames = []
        return self.path
