"""Learned components over trained checkpoints (``buds train`` run folders).

Each wrapper selects its cameras from its checkpoint's config: an acting policy from its network config's
``cameras`` and ``proprio_keys``, the restab classifier from ``ClassifierConfig.cameras``; the keypoint and grasp
models read the task's keypoint camera (the camera their annotated images came from). Acting policies of any
registered algorithm (``bc_rnn``, ``chunk``, ...) load through :func:`load_bc_policy`, which builds the run-time
wrapper the policy registry names for the checkpoint's ``policy``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from buds import keys
from buds.errors import CheckpointError
from buds.models.classifier import RestabClassifier
from buds.models.heatmap import KeypointHeatmapNet, RefinedPointNet
from buds.policy.base import KeypointPrediction, PolicyWrapper
from buds.policy.bc_rnn import BCRNNPolicy


class HeatmapPointModel:
    """f^k or f^g: the heatmap peak of ``camera``'s RGB image, in that image's pixels."""

    def __init__(self, net: KeypointHeatmapNet | RefinedPointNet, camera: str):
        self.net, self.camera = net, camera

    def predict(self, obs: dict[str, np.ndarray]) -> KeypointPrediction:
        uv = self.net.predict(obs[keys.image_key(self.camera)])
        return KeypointPrediction(px=np.asarray(uv, dtype=float), camera=self.camera)


class ClassifierRestab:
    """f^r: the classifier's probability from the cameras it was trained on; ``threshold`` is the decision
    threshold stored in the checkpoint (chosen on validation episodes at training time)."""

    def __init__(self, net: RestabClassifier):
        self.net = net
        self.cameras = tuple(dict.fromkeys((*net.config.cameras, *(c for c, _, _ in net.config.point_crops))))
        self.threshold = float(net.threshold)

    def probability(self, obs: dict[str, np.ndarray]) -> float:
        # the network decides whether it reads the pose (point crops, the TCP offset) and says so if it is missing
        return self.net.predict({c: obs[keys.image_key(c)] for c in self.cameras}, obs.get(keys.EE_POSE))


def load_checkpoint(path: str | os.PathLike, expected_class: type):
    """``load_model`` plus a check of the model class, with an error that names the folder.

    Raises:
        CheckpointError: missing or broken folder, or a model of another class.
    """
    from buds.training.load import load_model

    model, _ = load_model(path)
    if not isinstance(model, expected_class):
        raise CheckpointError(f"{path}: holds a {type(model).__name__}, expected a {expected_class.__name__}")
    return model


def load_point_model(path: str | os.PathLike, camera: str) -> HeatmapPointModel:
    """f^k / f^g from a ``keypoint`` or ``grasp`` run folder; coarse to fine when it holds a ``refine/`` model
    (:class:`~buds.models.heatmap.RefinedPointNet`, keeping the coarse point where the fine one moved further than
    its training jitter)."""
    from buds.training.checkpoint import read_config
    from buds.training.keypoint import REFINE_FOLDER

    net = load_checkpoint(path, KeypointHeatmapNet)
    fine = Path(path) / REFINE_FOLDER
    if (fine / "config.json").exists():
        jitter = read_config(fine)["train"].get("refine_jitter_px")
        net = RefinedPointNet(net, load_checkpoint(fine, KeypointHeatmapNet), jitter_px=jitter)
    return HeatmapPointModel(net, camera)


def load_restab(path: str | os.PathLike) -> ClassifierRestab:
    """f^r from a ``restab`` run folder."""
    return ClassifierRestab(load_checkpoint(path, RestabClassifier))


def load_bc_policy(path: str | os.PathLike, action_dims: tuple[int, ...], select: slice | None = None) -> PolicyWrapper:
    """The run-time wrapper of a behaviour-cloned policy run folder (any registered ``policy``) whose action
    dimension is one of ``action_dims``; ``select`` picks the action entries used.

    Raises:
        CheckpointError: not a policy run folder, an unregistered policy, or another action dimension.
    """
    from buds.training.config import PolicyTrainConfig
    from buds.training.load import load_model
    from buds.training.registry import get_policy

    net, config = load_model(path)
    if not isinstance(config, PolicyTrainConfig):
        raise CheckpointError(f"{path}: holds a {config.kind!r} model, expected an acting policy (a BC run folder)")
    spec = get_policy(config.policy)
    if net.config.action_dim not in action_dims:
        raise CheckpointError(
            f"{path}: policy {spec.name!r} outputs {net.config.action_dim}-D actions; this role needs one of "
            f"{action_dims}"
        )
    return spec.wrapper.from_trained(net, config, select)


__all__ = ["BCRNNPolicy", "ClassifierRestab", "HeatmapPointModel", "load_bc_policy", "load_point_model", "load_restab"]
