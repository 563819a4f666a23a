"""Train the restabilizing classifier f^r; validation (by episode) gives F1, precision, recall, accuracy."""

from __future__ import annotations

import numpy as np
import torch

from buds.data.restab import read_restab_set
from buds.data.split import valid_episodes
from buds.errors import DatasetError
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.training.augment import augment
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


def run(config: RestabTrainConfig) -> TrainResult:
    """Train on the restab set ``config.data``; write the run folder ``config.out``; return the result."""
    rs = read_restab_set(config.data, list(config.cameras) or None)
    cameras = rs.cameras
    if not cameras:
        raise DatasetError(f"{config.data}: no cameras recorded; pass cameras explicitly")
    valid = valid_episodes(rs.episodes.tolist(), config.valid_fraction)
    is_valid = np.isin(rs.episodes, list(valid))
    arch = ClassifierConfig(
        depth=config.depth, cameras=cameras, image_size=tuple(config.image_size), width=config.width
    )
    model = seeded_init(config.seed, lambda: RestabClassifier(arch))
    if config.pretrained:
        model.backbone.load_pretrained(config.pretrained)

    def subset(mask: np.ndarray) -> RestabSamples:
        return RestabSamples({c: v[mask] for c, v in rs.images.items()}, rs.labels[mask], cameras, arch.image_size)

    base, valid_set = subset(~is_valid), subset(is_valid)
    train_set = Repeat(base, max(1, config.augment_factor) * len(base))

    def prepare(batch: dict, device: torch.device, g: torch.Generator) -> dict:
        images = batch["images"].to(device).float()  # (B, N_cam, 3, H, W)
        if config.augment_factor:
            images = augment(images.flatten(0, 1), None, g)[0].reshape(images.shape)
        return {"images": images, "label": batch["label"].to(device)}

    def objective(m: RestabClassifier, batch: dict) -> torch.Tensor:
        return m.loss(batch["images"], batch["label"])

    def evaluate(m: RestabClassifier) -> dict:
        if len(valid_set) == 0:
            return {}
        device = next(m.parameters()).device
        logits = torch.cat(
            [m(valid_set.images[s : s + 32].to(device).float()).cpu() for s in range(0, len(valid_set), 32)]
        )
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, valid_set.labels).item()
        return {"valid_loss": loss, **classification_metrics((logits > 0).numpy(), valid_set.labels.numpy())}

    return fit(model, train_set, objective, evaluate, config, prepare)
