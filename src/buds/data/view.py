"""``buds data view``: contact sheets (keypoints drawn) and an episode video, for looking at a dataset."""

from __future__ import annotations

import os

import imageio.v2 as imageio
import numpy as np

from buds import keys
from buds.data.episodes import read_episodes, read_split
from buds.data.h5append import open_dataset
from buds.data.keypoints import read_keypoint_set
from buds.data.restab import read_restab_set

RED = np.array([255, 0, 0], np.uint8)
GREEN = np.array([0, 200, 0], np.uint8)


def draw_cross(image: np.ndarray, u: float, v: float, color=RED, size: int = 4) -> np.ndarray:
    """A copy of ``image`` (H, W, 3) with a cross at pixel coordinates (u, v) (corner origin)."""
    out = image.copy()
    h, w = out.shape[:2]
    c, r = int(np.floor(u)), int(np.floor(v))
    for d in range(-size, size + 1):
        if 0 <= r < h and 0 <= c + d < w:
            out[r, c + d] = color
        if 0 <= r + d < h and 0 <= c < w:
            out[r + d, c] = color
    return out


def frame_border(image: np.ndarray, color, width: int = 2) -> np.ndarray:
    out = image.copy()
    out[:width], out[-width:], out[:, :width], out[:, -width:] = color, color, color, color
    return out


def contact_sheet(images: list[np.ndarray], columns: int = 8) -> np.ndarray:
    """Tile equally sized (H, W, 3) images into one image, ``columns`` per row, 2-px black gaps."""
    h, w = images[0].shape[:2]
    rows = -(-len(images) // columns)
    sheet = np.zeros((rows * (h + 2), columns * (w + 2), 3), np.uint8)
    for i, im in enumerate(images):
        r, c = divmod(i, columns)
        sheet[r * (h + 2) : r * (h + 2) + h, c * (w + 2) : c * (w + 2) + w] = im
    return sheet


def view(path: str | os.PathLike, out_dir: str | os.PathLike, max_images: int = 64, episode: int = 0) -> list[str]:
    """Write contact sheets (for episode files also an mp4 of one episode) to ``out_dir``; return paths."""
    os.makedirs(out_dir, exist_ok=True)
    with open_dataset(path) as f:
        kind = f.attrs.get(keys.FILE_KIND, "episodes")
    written = []
    if kind == "keypoints":
        ks = read_keypoint_set(path)
        tiles = [draw_cross(im, *kp) for im, kp in zip(ks.images[:max_images], ks.keypoints[:max_images], strict=True)]
        written.append(_save(contact_sheet(tiles), out_dir, "keypoints.png"))
    elif kind == "restab":
        rs = read_restab_set(path)
        for cam, images in rs.images.items():
            idx = np.linspace(0, len(rs) - 1, min(max_images, len(rs))).astype(int)
            tiles = [frame_border(images[i], RED if rs.labels[i] else GREEN) for i in idx]
            written.append(_save(contact_sheet(tiles), out_dir, f"restab_{cam}.png"))
    else:
        names = [n for n in sum(read_split(path), []) if n]
        names.sort(key=lambda n: int(n.split("_")[-1]))
        if not names:
            return written
        name = names[min(episode, len(names) - 1)]
        ep = read_episodes(path, names=[name])[0]
        rgb_keys = [k for k, v in ep.obs.items() if v.dtype == np.uint8 and v.ndim == 4 and v.shape[-1] == 3]
        if not rgb_keys:
            return written
        frames = np.concatenate([ep.obs[k] for k in rgb_keys], axis=2)  # cameras side by side
        idx = np.linspace(0, len(frames) - 1, min(max_images, len(frames))).astype(int)
        written.append(_save(contact_sheet([frames[i] for i in idx], columns=4), out_dir, f"{name}_sheet.png"))
        video = os.path.join(out_dir, f"{name}.mp4")
        pad = [(0, 0), (0, frames.shape[1] % 2), (0, frames.shape[2] % 2), (0, 0)]  # even sizes for H.264
        imageio.mimwrite(video, np.pad(frames, pad), fps=10, macro_block_size=1)
        written.append(video)
    return written


def _save(image: np.ndarray, out_dir, name: str) -> str:
    path = os.path.join(out_dir, name)
    imageio.imwrite(path, image)
    return path


__all__ = ["contact_sheet", "draw_cross", "view"]
