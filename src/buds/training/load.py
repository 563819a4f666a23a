"""``load_model(DIR)``: a trained model in eval mode plus its typed training config."""

from __future__ import annotations

import os

import torch
from torch import nn

from buds.errors import CheckpointError, ConfigError
from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.training.checkpoint import load_weights, read_config
from buds.training.config import TrainConfig, config_from_json

MODEL_CLASSES = {
    "KeypointHeatmapNet": (KeypointHeatmapNet, HeatmapConfig),
    "RestabClassifier": (RestabClassifier, ClassifierConfig),
    "BCRNN": (BCRNN, BCRNNConfig),
}


def load_model(out: str | os.PathLike, device: str = "cpu") -> tuple[nn.Module, TrainConfig]:
    """Rebuild the model saved in the run folder ``out`` (by ``buds train``) in eval mode, on ``device``.

    Returns (model, training config). Keypoint/grasp models have ``predict(images)``, the restab classifier
    ``predict(images_by_camera)``, BC-RNN policies ``reset()`` and ``act(obs)``.

    Raises:
        CheckpointError: files missing, an unknown model class, or weights that do not match the config.
    """
    meta = read_config(out)
    name = meta["model_class"]
    if name not in MODEL_CLASSES:
        raise CheckpointError(f"{out}: model_class {name!r} unknown; expected one of {sorted(MODEL_CLASSES)}")
    model_cls, arch_cls = MODEL_CLASSES[name]
    # A hand-edited config.json can hold any JSON: every way building from it fails is a CheckpointError.
    try:
        arch = arch_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["model"].items()})
        train_config = config_from_json(meta["train"])
        model = model_cls(arch)
    except (TypeError, KeyError, ValueError, AttributeError, RuntimeError, ConfigError) as exc:
        raise CheckpointError(f"{out}: config.json does not describe a {name} ({type(exc).__name__}: {exc})") from exc
    load_weights(out, model, meta)
    return model.to(torch.device(device)).eval(), train_config
