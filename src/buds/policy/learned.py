"""Learned components over trained checkpoints (``buds train`` run folders).

Each wrapper selects its cameras from its checkpoint's config: the BC-RNN from ``BCRNNConfig.cameras`` and
``proprio_keys``, the restab classifier from ``ClassifierConfig.cameras``; the keypoint and grasp models read
the task's keypoint camera (the camera their annotated images came from).
"""

from __future__ import annotations

import os

import numpy as np

from buds import keys
from buds.errors import CheckpointError
from buds.models.bc_rnn import BCRNN
from buds.models.classifier import RestabClassifier
from buds.models.heatmap import KeypointHeatmapNet
from buds.policy.base import KeypointPrediction


class HeatmapPointModel:
    """f^k or f^g: the heatmap peak of ``camera``'s RGB image, in that image's pixels."""

    def __init__(self, net: KeypointHeatmapNet, camera: str):
        self.net, self.camera = net, camera

    def predict(self, obs: dict[str, np.ndarray]) -> KeypointPrediction:
        uv = self.net.predict(obs[keys.image_key(self.camera)])
        return KeypointPrediction(px=np.asarray(uv, dtype=float), camera=self.camera)


class ClassifierRestab:
    """f^r: the classifier's probability from the cameras it was trained on; ``threshold`` is the decision
    threshold stored in the checkpoint (chosen on validation episodes at training time)."""

    def __init__(self, net: RestabClassifier):
        self.net = net
        self.cameras = tuple(net.config.cameras)
        self.threshold = float(net.threshold)

    def probability(self, obs: dict[str, np.ndarray]) -> float:
        return self.net.predict({c: obs[keys.image_key(c)] for c in self.cameras})


class BCRNNPolicy:
    """A BC-RNN at run time; ``dims`` selects the action entries used (e.g. a stabilizer's Δxyz).

    Args:
        net: the loaded :class:`~buds.models.bc_rnn.BCRNN`.
        dims: indices of the output kept (``None``: all).
    """

    def __init__(self, net: BCRNN, dims: slice | None = None):
        self.net, self.dims = net, dims
        self.cameras = tuple(net.config.cameras)
        self.action_dim = int(net.config.action_dim)

    def reset(self) -> None:
        self.net.reset()

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        a = self.net.act(obs)
        return a if self.dims is None else a[self.dims]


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
    """f^k / f^g from a ``keypoint`` or ``grasp`` run folder."""
    return HeatmapPointModel(load_checkpoint(path, KeypointHeatmapNet), camera)


def load_restab(path: str | os.PathLike) -> ClassifierRestab:
    """f^r from a ``restab`` run folder."""
    return ClassifierRestab(load_checkpoint(path, RestabClassifier))


def load_bc_policy(path: str | os.PathLike, action_dims: tuple[int, ...], select: slice | None = None) -> BCRNNPolicy:
    """A BC-RNN run folder whose action dimension is one of ``action_dims``.

    Raises:
        CheckpointError: the policy outputs another action dimension.
    """
    net = load_checkpoint(path, BCRNN)
    if net.config.action_dim not in action_dims:
        raise CheckpointError(
            f"{path}: BC-RNN outputs {net.config.action_dim}-D actions; this role needs one of {action_dims}"
        )
    return BCRNNPolicy(net, select)
