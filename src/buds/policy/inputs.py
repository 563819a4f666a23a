"""One robot observation -> the tensors a policy network reads (batch of one)."""

from __future__ import annotations

import numpy as np
import torch

from buds.models.image import to_tensor, view_images


def policy_inputs(
    obs: dict[str, np.ndarray],
    cameras: tuple[str, ...],
    image_size: tuple[int, int],
    proprio_keys: tuple[str, ...],
    device: torch.device,
    crops: tuple = (),
) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """Images ``{camera: float (1, 3, h, w)}`` in [0, 255] at ``image_size=(w, h)`` and proprio ``(1, P)``.

    Args:
        obs: ``obs["<camera>_rgb"]`` uint8 (H, W, 3) for each camera and ``obs[key]`` for each proprio key.
        cameras: the image inputs: camera names, or names of ``crops`` (:data:`buds.models.image.Crop`).

    Raises:
        KeyError: the observation lacks a proprio key the policy was trained on.
    """
    images = {cam: to_tensor(view_images(obs, cam, crops), image_size).to(device) for cam in cameras}
    missing = [k for k in proprio_keys if k not in obs]
    if missing:
        raise KeyError(f"observation lacks {missing}, which this policy was trained on; it has {sorted(obs)}")
    parts = [np.asarray(obs[k], dtype=np.float32).reshape(-1) for k in proprio_keys]
    proprio = torch.as_tensor(np.concatenate(parts) if parts else np.zeros(0, np.float32), device=device)
    return images, proprio[None]
