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


def overhead_calibration() -> dict:
    """``CameraInfo.to_dict()`` of an 80x60 camera 1 m above the world origin, looking down."""
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[2, 3] = 1.0
    return {"K": [[60.0, 0, W / 2], [0, 60.0, H / 2], [0, 0, 1]], "T_world_cam": T.tolist(), "width": W, "height": H}


def episodes_file(path, n: int = 2, steps: int = 12, pose: bool = False):
    """``n`` rollouts of ``steps`` steps; ``pose``: as ``buds run-real --record`` writes them, with ``ee_pose``
    observations (the left TCP moving along x) and the overhead camera's calibration and the stabilizer arm."""
    rng = np.random.default_rng(1)
    meta = {"env_name": "real"}
    if pose:
        meta.update(calibration={"overhead": overhead_calibration()}, stabilizer_arm="left")
    with EpisodeWriter(path, env_meta=meta) as w:
        for _ in range(n):
            for t in range(steps):
                obs = {
                    "overhead_rgb": np.full((H, W, 3), 10 * t, np.uint8),
                    "wrist_rgb": rng.integers(0, 255, (H, W, 3), dtype=np.uint8),
                    "proprio": np.zeros(14, np.float32),
                }
                if pose:
                    obs["ee_pose"] = np.array(
                        [0.02 * t - 0.1, 0, 0.2, 1, 0, 0, 0] + [0.3, 0, 0.2, 1, 0, 0, 0], np.float32
                    )
                w.add_step(obs, np.zeros(3, np.float32))
            w.end_episode()
    return path
