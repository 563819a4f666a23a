"""Small sources for the annotation tool's tests: an images folder and an episode file."""

from __future__ import annotations

import numpy as np

from buds.data.episodes import EpisodeWriter
from buds.real.recorded import write_frame

W, H = 80, 60


def images_folder(root, n: int = 3):
    """``root/overhead/00000i_rgb.png`` + depth, as a recorded camera folder; returns the folder."""
    rng = np.random.default_rng(0)
    for i in range(n):
        rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        rgb[20:40, 30:50] = (255, 200, 0)
        write_frame(root, "overhead", i, rgb, np.full((H, W), 0.9, np.float32))
    return root / "overhead"


def episodes_file(path, n: int = 2, steps: int = 12):
    rng = np.random.default_rng(1)
    with EpisodeWriter(path, env_meta={"env_name": "real"}) as w:
        for _ in range(n):
            for t in range(steps):
                obs = {
                    "overhead_rgb": np.full((H, W, 3), 10 * t, np.uint8),
                    "wrist_rgb": rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
                    "proprio": np.zeros(14, np.float32),
                }
                w.add_step(obs, np.zeros(3, np.float32))
            w.end_episode()
    return path
