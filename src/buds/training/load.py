"""``load_model(DIR)``: a trained model in eval mode plus its typed training config."""

from __future__ import annotations

import os

import torch
from torch import nn

from buds.errors import CheckpointError, ConfigError
from buds.models.classifier import ClassifierConfig, RestabClassifier
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.training.checkpoint import load_weights, read_config
from buds.training.config import PolicyTrainConfig, TrainConfig, config_from_json
from buds.training.registry import get_policy, policy_names, policy_specs

# The image models; every acting-policy network comes from the policy registry (buds.training.registry).
MODEL_CLASSES = {
    "KeypointHeatmapNet": (KeypointHeatmapNet, HeatmapConfig),
    "RestabClassifier": (RestabClassifier, ClassifierConfig),
}


def model_classes() -> dict[str, tuple[type[nn.Module], type]]:
    """Class name -> (network class, architecture config class) of every loadable model."""
    return {**MODEL_CLASSES, **{s.model_class.__name__: (s.model_class, s.model_config) for s in policy_specs()}}


def load_model(out: str | os.PathLike, device: str = "cpu") -> tuple[nn.Module, TrainConfig]:
    """Rebuild the model saved in the run folder ``out`` (by ``buds train``) in eval mode, on ``device``.

    Returns (model, training config). Keypoint/grasp models have ``predict(images)``, the restab classifier
    ``predict(images_by_camera)``; a policy network (its ``policy`` in the registry) runs through its wrapper,
    ``buds.policy.learned.load_bc_policy``.

    Raises:
        CheckpointError: files missing, an unknown model class, or weights that do not match the config.
    """
    meta = read_config(out)
    name = meta["model_class"]
    classes = model_classes()
    policy = meta["train"].get("policy")
    if isinstance(policy, str) and policy not in policy_names():
        raise CheckpointError(
            f"{out}: trained with policy {policy!r}, not registered here; valid policy names: {', '.join(policy_names())}"
        )
    if name not in classes:
        raise CheckpointError(f"{out}: model_class {name!r} unknown; expected one of {sorted(classes)}")
    model_cls, arch_cls = classes[name]
    # A hand-edited config.json can hold any JSON: every way building from it fails is a CheckpointError.
    try:
        arch = arch_cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta["model"].items()})
        train_config = config_from_json(meta["train"])
        model = model_cls(arch)
    except (TypeError, KeyError, ValueError, AttributeError, RuntimeError, ConfigError) as exc:
        raise CheckpointError(f"{out}: config.json does not describe a {name} ({type(exc).__name__}: {exc})") from exc
    if isinstance(train_config, PolicyTrainConfig) and get_policy(train_config.policy).model_class is not model_cls:
        raise CheckpointError(f"{out}: policy {train_config.policy!r} does not train a {name}; was config.json edited?")
    load_weights(out, model, meta)
    # Channels-last convolutions, as in training: f^r's decision took 0.73x the time on this CPU, π^a's encoder 0.69x.
    model = model.to(torch.device(device), memory_format=torch.channels_last)
    return model.eval(), train_config
