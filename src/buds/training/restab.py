"""Train the restabilizing classifier f^r; validation (by episode) gives F1, precision, recall, accuracy.

Each validation also chooses the run-time threshold (the F1-best probability on the validation episodes) and
stores it in the model's ``threshold`` buffer, so the saved checkpoint carries it.
"""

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


THRESHOLDS = np.round(np.arange(0.05, 1.0, 0.025), 3)


def best_threshold(probs: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(threshold, F1): the probability threshold of :data:`THRESHOLDS` with the highest F1 (the highest such
    threshold on ties: a spurious restabilize costs more than a late one)."""
    scores = [classification_metrics(probs >= t, labels)["f1"] for t in THRESHOLDS]
    best = max(range(len(THRESHOLDS)), key=lambda i: (round(scores[i], 9), THRESHOLDS[i]))
    return float(THRESHOLDS[best]), float(scores[best])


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
        labels = valid_set.labels.numpy()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, valid_set.labels).item()
        threshold, f1 = best_threshold(torch.sigmoid(logits).numpy(), labels)
        m.threshold.fill_(threshold)  # the run-time threshold travels with the checkpoint
        metrics = classification_metrics((logits > 0).numpy(), labels)
        return {"valid_loss": loss, **metrics, "threshold": threshold, "f1_at_threshold": f1}

    return fit(model, train_set, objective, evaluate, config, prepare)
