"""``buds render``: every camera's RGB, metric depth and calibration for one seeded scene, written to a folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from buds.errors import ConfigError
from buds.keys import CAMERAS


@dataclass(frozen=True)
class RenderConfig:
    """Args of :func:`run`."""

    task: str
    out: Path
    seed: int = 0
    width: int = 160
    height: int = 120
    variant: str = "train"
    start: str | None = None
    cameras: tuple[str, ...] = CAMERAS

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1280 and 16 <= self.height <= 960):
            raise ConfigError(f"image size {self.width}x{self.height} outside 16x16 .. 1280x960")


def parse_size(text: str) -> tuple[int, int]:
    """``"160x120"`` → ``(160, 120)``; a clear error otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise ConfigError(f"--size {text!r} is not WIDTHxHEIGHT, e.g. 160x120 or 640x480") from exc
    return w, h


def colorize_depth(depth: np.ndarray) -> np.ndarray:
    """A viridis-coloured uint8 (H, W, 3) image of a depth map (near = bright); invalid pixels black."""
    from matplotlib import colormaps

    valid = depth > 0
    out = np.zeros((*depth.shape, 3), dtype=np.uint8)
    if valid.any():
        lo, hi = np.percentile(depth[valid], [1, 99])
        t = np.clip((hi - depth) / max(hi - lo, 1e-6), 0, 1)
        out[valid] = (colormaps["viridis"](t[valid])[:, :3] * 255).astype(np.uint8)
    return out


def run(config: RenderConfig) -> dict:
    """Render the scene after ``reset(seed)``; returns ``{camera: calibration dict}`` (also in cameras.json)."""
    import imageio.v3 as iio

    from buds.sim.env import BudsEnv

    kwargs = {} if config.start is None else {"start": config.start}
    env = BudsEnv(
        config.task, variant=config.variant, cameras=config.cameras, width=config.width, height=config.height, **kwargs
    )
    try:
        env.reset(seed=config.seed)
        out = Path(config.out)
        out.mkdir(parents=True, exist_ok=True)
        cameras = {}
        for name in config.cameras:
            rgb, depth = env.render_camera(name, depth=True)
            iio.imwrite(out / f"{name}_rgb.png", rgb)
            np.save(out / f"{name}_depth.npy", depth)
            iio.imwrite(out / f"{name}_depth.png", colorize_depth(depth))
            cameras[name] = env.camera(name).to_dict()
        (out / "cameras.json").write_text(json.dumps(cameras, indent=2))
        return cameras
    finally:
        env.close()
