"""Train the restabilizing classifier f^r; validation (by episode) gives F1, precision, recall, accuracy.

Each validation also chooses the run-time threshold (:func:`fire_threshold`: the highest at which f^r still fires
in every validation rollout) and stores it in the model's ``threshold`` buffer, so the saved checkpoint carries it.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import torch

from buds.data.atomic import atomic_write_text
from buds.data.restab import read_restab_set
from buds.data.split import valid_episodes
from buds.errors import DatasetError
from buds.models.classifier import ClassifierConfig, RestabClassifier, input_views, offset_input
from buds.training.augment import augment, colour_config
from buds.training.config import RestabTrainConfig
from buds.training.datasets import Repeat, RestabSamples
from buds.training.loop import TrainResult, fit, seeded_init


def classification_metrics(pred: np.ndarray, label: np.ndarray) -> dict:
    """F1, precision, recall and accuracy of boolean predictions against 0/1 labels."""
    pred, label = pred.astype(bool), label.astype(bool)
    tp, fp, fn = np.sum(pred & label), np.sum(pred & ~label), np.sum(~pred & label)
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {
        "f1": float(f1),
        "precision": float(precision),
        "recall": float(recall),
        "accuracy": float(np.mean(pred == label)),
    }


THRESHOLDS = np.round(np.arange(0.05, 1.0, 0.025), 3)


def best_threshold(probs: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(threshold, F1): the probability threshold of :data:`THRESHOLDS` with the highest F1 (the highest such
    threshold on ties: a spurious restabilize costs more than a late one)."""
    scores = [classification_metrics(probs >= t, labels)["f1"] for t in THRESHOLDS]
    best = max(range(len(THRESHOLDS)), key=lambda i: (round(scores[i], 9), THRESHOLDS[i]))
    return float(THRESHOLDS[best]), float(scores[best])


def _fires(probs: np.ndarray, steps: np.ndarray, threshold: float, consecutive: int) -> bool:
    """Whether ``consecutive`` successive steps (by step index) have a probability at or above ``threshold``."""
    order = np.argsort(steps)
    run, previous = 0, None
    for step, hit in zip(steps[order], probs[order] >= threshold, strict=True):
        run = (run + 1 if previous is not None and step == previous + 1 else 1) if hit else 0
        previous = step
        if run >= consecutive:
            return True
    return False


def fire_threshold(
    probs: np.ndarray, labels: np.ndarray, episodes: np.ndarray, steps: np.ndarray, consecutive: int
) -> float | None:
    """The highest threshold of :data:`THRESHOLDS` at which f^r, firing after ``consecutive`` positive steps in a
    row as the loop does, still fires on the 1-labelled frames of every validation rollout; ``None`` if none does.

    The threshold is as sure as it can be without missing a needed restabilize. That is the right trade: a
    restabilize a few steps late costs those steps, one a few steps early loses the sub-goal. (Frame-level F1
    chose thresholds near 0.3 that fired while the first plate was 96 % ground.)
    """
    needing = np.unique(episodes[labels == 1])
    for t in THRESHOLDS[::-1]:
        if all(
            _fires(probs[m], steps[m], float(t), consecutive)
            for m in ((episodes == e) & (labels == 1) for e in needing)
        ):
            return float(t)
    return None


def validate(
    m: RestabClassifier, valid_set: RestabSamples, episodes: np.ndarray, steps: np.ndarray, consecutive: int
) -> dict:
    """Validation metrics of ``m``; sets its ``threshold`` buffer (:func:`fire_threshold`, else the F1-best)."""
    if len(valid_set) == 0:
        return {}
    device = next(m.parameters()).device
    offsets = valid_set.offsets

    def batch(s: int) -> torch.Tensor:
        offset = None if offsets is None else offsets[s : s + 32].to(device)
        return m(valid_set.images[s : s + 32].to(device).float(), offset).cpu()

    with torch.no_grad():
        logits = torch.cat([batch(s) for s in range(0, len(valid_set), 32)])
    labels, probs = valid_set.labels.numpy(), torch.sigmoid(logits).numpy()
    loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, valid_set.labels).item()
    f1_threshold, f1_best = best_threshold(probs, labels)
    threshold = fire_threshold(probs, labels, episodes, steps, consecutive)
    threshold = f1_threshold if threshold is None else threshold
    m.threshold.fill_(threshold)  # the run-time threshold travels with the checkpoint
    at = classification_metrics(probs >= threshold, labels)
    return {
        "valid_loss": loss,
        **classification_metrics((logits > 0).numpy(), labels),
        "threshold": threshold,
        "precision_at_threshold": at["precision"],
        "recall_at_threshold": at["recall"],
        "f1_best_threshold": f1_threshold,
        "f1_best": f1_best,
    }


def _split(rs, valid_fraction: float, arch: ClassifierConfig) -> tuple[RestabSamples, RestabSamples, np.ndarray]:
    """(training samples, validation samples, validation mask): validation is whole episodes, evenly spaced."""
    is_valid = np.isin(rs.episodes, list(valid_episodes(rs.episodes.tolist(), valid_fraction)))
    views = input_views(arch, rs.images, rs.ee_pose)
    offsets = offset_input(arch, rs.ee_pose)

    def subset(mask: np.ndarray) -> RestabSamples:
        return RestabSamples(
            [v[mask] for v in views], rs.labels[mask], arch.image_size, None if offsets is None else offsets[mask]
        )

    return subset(~is_valid), subset(is_valid), is_valid


def architecture(config: RestabTrainConfig, rs) -> ClassifierConfig:
    """f^r's architecture for the restab set ``rs``: its cameras (or ``config.cameras``), ``config.point_crops``
    with the calibration the set recorded, and ``config.tcp_offset``.

    Raises:
        DatasetError: no cameras recorded, point crops of a set without the stabilizer's pose or the crop
            cameras' calibration, or the TCP offset of a set without the arms' poses (a set collected before the
            fourteenth pass: collect it again).
    """
    if not rs.cameras:
        raise DatasetError(f"{config.data}: no cameras recorded; pass cameras explicitly")
    if config.tcp_offset and rs.ee_pose is None:
        raise DatasetError(
            f"{config.data}: tcp_offset needs the arms' poses (ee_pose), which this set lacks; collect it again with "
            "this buds (buds collect --kind restab), or train without --tcp-offset"
        )
    crops = config.point_crops
    calibration = rs.calibration or {}
    if crops:
        lacking = [c for c, _, _ in crops if c not in calibration]
        if rs.ee_pose is None or lacking or not rs.stabilizer_arm:
            raise DatasetError(
                f"{config.data}: point crops {[c for c, _, _ in crops]} need the stabilizer's pose and the "
                f"calibration of each crop's camera, which this set lacks (calibrated: {sorted(calibration)}); "
                "collect it again with this buds (buds collect --kind restab), or annotate a recording made with "
                "it (buds run-real --record, buds teleop)"
            )
        absent = [c for c, _, _ in crops if c not in rs.images]
        if absent:
            raise DatasetError(f"{config.data}: point crops of {absent}, which the set has no images of")
    return ClassifierConfig(
        depth=config.depth,
        cameras=tuple(config.cameras) or rs.cameras,
        image_size=tuple(config.image_size),
        width=config.width,
        point_crops=crops,
        calibration=tuple((c, calibration[c]) for c, _, _ in crops),
        stabilizer_arm=rs.stabilizer_arm or "left",
        tcp_offset=config.tcp_offset,
    )


def _cameras_read(cameras, point_crops) -> list[str]:
    """The cameras to read of a restab set: ``cameras`` and the point crops' (none: every camera)."""
    return list(dict.fromkeys((*cameras, *(c for c, _, _ in point_crops)))) if cameras else []


def calibrate(run_dir: str | os.PathLike) -> dict:
    """Choose a trained f^r's threshold again on its validation rollouts (:func:`validate`) and rewrite it into
    the run folder's checkpoint and ``metrics.json``, the weights unchanged: for a classifier trained before the
    threshold rule changed. Returns the new metrics."""
    from buds.training.checkpoint import save_checkpoint
    from buds.training.load import load_model

    model, config = load_model(run_dir)
    rs = read_restab_set(config.data, _cameras_read(model.config.cameras, model.config.point_crops))
    _, valid_set, is_valid = _split(rs, config.valid_fraction, model.config)
    metrics = validate(model, valid_set, rs.episodes[is_valid], rs.steps[is_valid], config.consecutive)
    save_checkpoint(run_dir, model, config)
    path = Path(run_dir) / "metrics.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    atomic_write_text(path, json.dumps({**old, **metrics}, indent=2))
    return metrics


def run(config: RestabTrainConfig) -> TrainResult:
    """Train on the restab set ``config.data``; write the run folder ``config.out``; return the result."""
    rs = read_restab_set(config.data, _cameras_read(config.cameras, config.point_crops) or None)
    arch = architecture(config, rs)
    model = seeded_init(config.seed, lambda: RestabClassifier(arch))
    if config.pretrained:
        model.backbone.load_pretrained(config.pretrained)

    base, valid_set, is_valid = _split(rs, config.valid_fraction, arch)
    train_set = Repeat(base, max(1, config.augment_factor) * len(base))

    def prepare(batch: dict, device: torch.device, g: torch.Generator) -> dict:
        images = batch["images"].to(device).float()  # (B, N_cam, 3, H, W)
        if config.augment_factor:
            images = augment(images.flatten(0, 1), None, g, colour_config(config.colour_augment))[0].reshape(
                images.shape
            )
        offset = batch["offset"].to(device) if "offset" in batch else None
        return {"images": images, "label": batch["label"].to(device), "offset": offset}

    def objective(m: RestabClassifier, batch: dict) -> torch.Tensor:
        return m.loss(batch["images"], batch["label"], batch["offset"])

    def evaluate(m: RestabClassifier) -> dict:
        return validate(m, valid_set, rs.episodes[is_valid], rs.steps[is_valid], config.consecutive)

    return fit(model, train_set, objective, evaluate, config, prepare)
