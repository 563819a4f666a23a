"""Train the keypoint heatmap model: f^k (kind ``keypoint``) or the grasp model f^g (kind ``grasp``).

Validation (split by episode) reports ``median_px_error`` (in the stored images' pixels),
``median_world_error_m`` (predicted pixel deprojected with the stored depth, K and T_world_cam, compared with
``point_world``) and ``in_region_rate`` (share of predictions inside the stored valid ``region``).

With ``refine_crop`` (:class:`~buds.training.config.KeypointTrainConfig`) a fine model on full-resolution crops
trains first, into ``out/refine/``; the main run's validation metrics are then those of coarse + fine
(:class:`~buds.models.heatmap.RefinedPointNet`), and ``coarse_`` metrics are the coarse model's alone.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from buds.data.keypoints import KeypointSet, read_keypoint_set
from buds.data.split import valid_episodes
from buds.geometry.camera import onto_surface
from buds.models.heatmap import (
    HeatmapConfig,
    KeypointHeatmapNet,
    RefinedPointNet,
    crop_images,
    crop_origins,
    heatmap_peak,
)
from buds.training.augment import augment, colour_config
from buds.training.config import KeypointTrainConfig
from buds.training.datasets import KeypointSamples, Repeat
from buds.training.loop import TrainResult, fit, seeded_init


def deproject(uv: np.ndarray, depth_m: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """World points (N, 3) of pixels ``uv`` (N, 2) at depths (N,): X_cam = depth * K^-1 [u, v, 1], then
    X_world = T_world_cam X_cam. ``K`` (N, 3, 3) uses the same corner-origin pixel coordinates as (u, v)."""
    rays = np.einsum("nij,nj->ni", np.linalg.inv(K), np.concatenate([uv, np.ones((len(uv), 1))], 1))
    x_cam = rays * depth_m[:, None]
    return np.einsum("nij,nj->ni", T_world_cam[:, :3, :3], x_cam) + T_world_cam[:, :3, 3]


def keypoint_metrics(pred_uv: np.ndarray, ks: KeypointSet, idx: np.ndarray, surface_z: float | None = None) -> dict:
    """Validation metrics of predictions ``pred_uv`` (N, 2) for samples ``idx`` of ``ks``.

    ``median_px_error`` over every sample; ``in_region_rate`` over the samples whose labelled point shows in the
    image (not where an arm covers it, as the actor's forearm covers Jacket Zip's mid-zip holds);
    ``median_world_error_m`` of the deprojected points, moved down to ``surface_z`` where they lie on an arm in
    front of the object, as the runtime moves them (:func:`buds.geometry.camera.onto_surface`; the task's
    ``seen_surface_z``, :func:`seen_surface_z`).
    """
    true_uv = ks.keypoints[idx]
    metrics = {"median_px_error": float(np.median(np.linalg.norm(pred_uv - true_uv, axis=1)))}
    h, w = ks.images.shape[1:3]
    col = np.clip(np.floor(pred_uv[:, 0]).astype(int), 0, w - 1)  # pixel j spans [j, j+1), centre j + 0.5
    row = np.clip(np.floor(pred_uv[:, 1]).astype(int), 0, h - 1)
    inside = (pred_uv[:, 0] >= 0) & (pred_uv[:, 0] < w) & (pred_uv[:, 1] >= 0) & (pred_uv[:, 1] < h)
    if ks.region is not None:
        true_px = np.clip(np.floor(true_uv).astype(int), 0, [w - 1, h - 1])
        shown = ks.region[idx, true_px[:, 1], true_px[:, 0]]  # the labelled point itself is seen
        if shown.any():
            metrics["in_region_rate"] = float(np.mean((inside & ks.region[idx, row, col])[shown]))
    if ks.depth is not None and ks.K is not None and ks.T_world_cam is not None and ks.point_world is not None:
        d = ks.depth[idx, row, col]
        valid = (d > 0) & inside
        err = np.full(len(idx), np.nan)
        if valid.any():
            T = ks.T_world_cam[idx][valid]
            pw = onto_surface(deproject(pred_uv[valid], d[valid], ks.K[idx][valid], T), T[:, :3, 3], surface_z)
            err[valid] = np.linalg.norm(pw - ks.point_world[idx][valid], axis=1)
        metrics["median_world_error_m"] = float(np.nanmedian(err)) if valid.any() else float("nan")
        metrics["valid_depth_rate"] = float(valid.mean())
    return metrics


def seen_surface_z(ks: KeypointSet, kind: str) -> float | None:
    """The height of the flat surface a ``kind`` (``keypoint``: the stabilizer's, ``grasp``: the actor's) point
    lies on in the set's task (:meth:`buds.taskspec.TaskSpec.seen_surface_z`); ``None`` for several tasks, an
    unregistered one (a real set) or one that does not say."""
    from buds.sim.task import make_task, task_names

    tasks = set(ks.tasks)
    if len(tasks) != 1 or (task := tasks.pop()) not in task_names():
        return None
    return make_task(task).seen_surface_z("actor" if kind == "grasp" else "stabilizer")


def split(ks: KeypointSet, valid_fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the train and validation samples, split by episode."""
    valid = valid_episodes(ks.episodes.tolist(), valid_fraction)
    is_valid = np.isin(ks.episodes, list(valid))
    return np.flatnonzero(~is_valid), np.flatnonzero(is_valid)


REFINE_FOLDER = "refine"
REFINE_MIN_RATIO = 2  # a fine model only where the stored images are this many times wider than the coarse input


def refines(config: KeypointTrainConfig, stored_size: tuple[int, int]) -> bool:
    """Whether a run trains a fine model: ``refine_crop`` is set and the stored images carry detail the coarse
    input loses (at least :data:`REFINE_MIN_RATIO` times its width; a task's ``keypoint_min_width``)."""
    return bool(config.refine_crop) and stored_size[0] >= REFINE_MIN_RATIO * config.image_size[0]


def _train_fine(config: KeypointTrainConfig, ks: KeypointSet, train_idx: np.ndarray) -> KeypointHeatmapNet:
    """The fine model of a coarse-to-fine point model: a heatmap network on jittered full-resolution crops."""
    crop = int(config.refine_crop)
    arch = HeatmapConfig(
        depth=config.depth,
        image_size=(crop, crop),
        decoder_channels=config.decoder_channels,
        sigma=config.refine_sigma,
        width=config.width,
    )
    fine_config = dataclasses.replace(
        config,
        out=str(Path(config.out) / REFINE_FOLDER),
        image_size=(crop, crop),
        epochs=config.refine_epochs or config.epochs,
        refine_crop=0,
        keep_best="",  # no validation set of crops: the last epoch
    )
    model = seeded_init(config.seed + 1, lambda: KeypointHeatmapNet(arch))
    images, keypoints = ks.images[train_idx], ks.keypoints[train_idx]
    index = torch.arange(len(train_idx))
    base = [{"index": i} for i in index]
    train_set = Repeat(base, max(1, config.augment_factor) * len(base))

    def prepare(batch: dict, device: torch.device, g: torch.Generator) -> dict:
        i = batch["index"].numpy()
        jitter = (torch.rand((len(i), 2), generator=g, device=g.device).cpu().numpy() * 2 - 1) * config.refine_jitter_px
        origins = crop_origins(keypoints[i] + jitter, crop)
        crops = torch.as_tensor(crop_images(images[i], origins, crop)).permute(0, 3, 1, 2).to(device).float()
        kp = torch.as_tensor(keypoints[i] - origins, dtype=torch.float32, device=device)
        if config.augment_factor:
            crops, kp = augment(crops, kp, g, colour_config(config.colour_augment))
        return {"image": crops, "keypoint": kp}

    def objective(m: KeypointHeatmapNet, batch: dict) -> torch.Tensor:
        return m.loss(batch["image"], batch["keypoint"])

    fit(model, train_set, objective, lambda m: {}, fine_config, prepare)
    return model.eval()


def run(config: KeypointTrainConfig) -> TrainResult:
    """Train on the keypoint set ``config.data``; write the run folder ``config.out``; return the result."""
    ks = read_keypoint_set(config.data)
    train_idx, valid_idx = split(ks, config.valid_fraction)
    fine = _train_fine(config, ks, train_idx) if refines(config, ks.image_size) else None
    arch = HeatmapConfig(
        depth=config.depth,
        image_size=tuple(config.image_size),
        decoder_channels=config.decoder_channels,
        width=config.width,
    )
    model = seeded_init(config.seed, lambda: KeypointHeatmapNet(arch))
    if config.pretrained:
        model.backbone.load_pretrained(config.pretrained)

    base = KeypointSamples(ks.images[train_idx], ks.keypoints[train_idx], arch.image_size)
    train_set = Repeat(base, max(1, config.augment_factor) * len(base))
    valid_set = KeypointSamples(ks.images[valid_idx], ks.keypoints[valid_idx], arch.image_size)
    scale = np.array([ks.image_size[0] / arch.image_size[0], ks.image_size[1] / arch.image_size[1]])
    surface_z = seen_surface_z(ks, config.kind)

    def prepare(batch: dict, device: torch.device, g: torch.Generator) -> dict:
        images, kp = batch["image"].to(device).float(), batch["keypoint"].to(device)
        if config.augment_factor:
            images, kp = augment(images, kp, g, colour_config(config.colour_augment))
        return {"image": images, "keypoint": kp}

    def objective(m: KeypointHeatmapNet, batch: dict) -> torch.Tensor:
        return m.loss(batch["image"], batch["keypoint"])

    def evaluate(m: KeypointHeatmapNet) -> dict:
        if len(valid_set) == 0:
            return {}
        device = next(m.parameters()).device
        preds, losses = [], []
        for start in range(0, len(valid_set), 32):
            images = valid_set.images[start : start + 32].to(device).float()
            kp = valid_set.keypoints[start : start + 32].to(device)
            losses.append(m.loss(images, kp).item() * len(images))
            preds.append(heatmap_peak(m(images)).cpu().numpy())
        pred_uv = np.concatenate(preds) * scale
        metrics = {"valid_loss": sum(losses) / len(valid_set), **keypoint_metrics(pred_uv, ks, valid_idx, surface_z)}
        if fine is not None:
            coarse = {f"coarse_{k}": v for k, v in metrics.items() if k != "valid_loss"}
            refined = RefinedPointNet(m, fine.to(device), config.refine_jitter_px)  # m: in eval mode here
            refined = refined.predict(ks.images[valid_idx])
            metrics = {**metrics, **keypoint_metrics(refined, ks, valid_idx, surface_z), **coarse}
        return metrics

    return fit(model, train_set, objective, evaluate, config, prepare)
