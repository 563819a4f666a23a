"""Small synthetic datasets (coloured disks on noise) for tests, benchmarks and smoke runs; no simulator.

The keypoint is the red disk's centre; a restab label turns 1 once the disk has crossed the image's middle;
episode actions steer the end effector (``ee_pos``) towards a green target disk drawn in the image.
"""

from __future__ import annotations

import os

import numpy as np

from buds import keys
from buds.data.episodes import EpisodeWriter
from buds.data.keypoints import KeypointSetWriter
from buds.data.restab import RestabSetWriter


def disk_image(
    rng: np.random.Generator, size: tuple[int, int], centers, colors, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Noise image uint8 (H, W, 3) with filled disks; returns it and the first disk's mask (H, W) bool."""
    w, h = size
    image = rng.integers(0, 80, size=(h, w, 3), dtype=np.uint8)
    vv, uu = np.mgrid[0:h, 0:w] + 0.5  # pixel centres
    first = None
    for (u, v), color in zip(centers, colors, strict=True):
        mask = (uu - u) ** 2 + (vv - v) ** 2 <= radius**2
        image[mask] = color
        first = mask if first is None else first
    return image, first


def intrinsics(size: tuple[int, int]) -> np.ndarray:
    """A pinhole K (3, 3) with focal length = width, principal point at the image centre (corner origin)."""
    w, h = size
    return np.array([[w, 0, w / 2], [0, w, h / 2], [0, 0, 1]], dtype=np.float32)


def write_keypoint_set(
    path: str | os.PathLike, n: int = 24, size=(64, 48), seed: int = 0, per_episode: int = 2, task: str = "synthetic"
):
    """``n`` images with a red disk centred on the keypoint; depth 1 m everywhere, camera at the origin; the
    samples say they come from ``task``."""
    rng = np.random.default_rng(seed)
    w, h = size
    K = intrinsics(size)
    with KeypointSetWriter(path, {"synthetic": True}) as writer:
        for i in range(n):
            uv = rng.uniform([0.2 * w, 0.2 * h], [0.8 * w, 0.8 * h])
            image, region = disk_image(rng, size, [uv], [(220, 30, 30)], radius=w / 10)
            depth = np.ones((h, w), np.float32)
            point = np.linalg.inv(K) @ np.array([uv[0], uv[1], 1.0])
            writer.add(
                image,
                uv,
                camera="overhead",
                task=task,
                episode=i // per_episode,
                seed=seed,
                depth=depth,
                region=region,
                point_world=point,
                K=K,
                T_world_cam=np.eye(4),
            )
    return path


SIDE_DEPTH_M = 1.0  # the synthetic side camera looks along world +z from the origin, this far from the points


def synthetic_side_camera(size=(64, 48)) -> dict:
    """``CameraInfo.to_dict()`` of :func:`write_restab_set`'s side camera: at the origin, looking along world +z,
    a focal length of the image width."""
    w, h = size
    return {"K": [[w, 0, w / 2], [0, w, h / 2], [0, 0, 1]], "T_world_cam": np.eye(4).tolist(), "width": w, "height": h}


def write_restab_set(
    path: str | os.PathLike, episodes: int = 6, steps: int = 10, size=(64, 48), seed: int = 0, pose: bool = False
):
    """Rollouts of a disk moving left to right; label 1 once it passes the middle. Cameras overhead, side.

    ``pose``: also record an ``ee_pose`` whose left (stabilizer) TCP is the side disk's centre as
    :func:`synthetic_side_camera` sees it, and that calibration."""
    rng = np.random.default_rng(seed)
    w, h = size
    extra = {"calibration": {"side": synthetic_side_camera(size)}, "stabilizer_arm": "left"} if pose else {}
    with RestabSetWriter(path, ("overhead", "side"), **extra) as writer:
        for e in range(episodes):
            v = rng.uniform(0.3 * h, 0.7 * h)
            for t in range(steps):
                u = (0.1 + 0.8 * t / max(steps - 1, 1)) * w
                top, _ = disk_image(rng, size, [(u, v)], [(220, 30, 30)], w / 8)
                side, _ = disk_image(rng, size, [(w - u, h / 2)], [(30, 30, 220)], w / 8)
                ee_pose = None
                if pose:
                    ee_pose = np.zeros(14, np.float32)
                    ee_pose[:3] = [(w - u - w / 2) / w * SIDE_DEPTH_M, 0.0, SIDE_DEPTH_M]
                writer.add_step({"overhead": top, "side": side}, int(u > w / 2), step=t, ee_pose=ee_pose)
            writer.end_episode(e)
    return path


def write_episodes(
    path: str | os.PathLike,
    episodes: int = 6,
    steps: int = 12,
    size=(64, 48),
    action_dim: int = 3,
    seed: int = 0,
    cameras=("overhead", "wrist"),
):
    """Episodes whose action moves ``ee_pos`` a third of the way to a target shown as a green disk."""
    rng = np.random.default_rng(seed)
    w, h = size
    with EpisodeWriter(path, {"env_name": "synthetic", "type": 0, "env_kwargs": {}}) as writer:
        for _ in range(episodes):
            pos = rng.uniform(-1, 1, 2)
            target = rng.uniform(-1, 1, 2)
            for t in range(steps):
                to_px = lambda p: ((p[0] + 1.25) / 2.5 * w, (p[1] + 1.25) / 2.5 * h)  # noqa: E731
                obs = {}
                for cam in cameras:
                    obs[keys.image_key(cam)] = disk_image(
                        rng, size, [to_px(pos), to_px(target)], [(220, 30, 30), (30, 220, 30)], w / 12
                    )[0]
                obs[keys.EE_POSE] = np.array([pos[0], pos[1], 0.0], np.float32)
                obs[keys.TCP_OFFSET] = np.array([*(target - pos), 0.0], np.float32)
                delta = (target - pos) / 3
                action = np.zeros(action_dim, np.float32)
                action[:2] = delta
                writer.add_step(obs, action, reward=float(t == steps - 1), done=t == steps - 1)
                pos = pos + delta
            writer.end_episode({"success": True})
    return path
