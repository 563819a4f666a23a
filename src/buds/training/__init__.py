"""Training: datasets over buds.data files, augmentation, the loop, checkpoints, one ``run`` per kind.

The policy roles (``acting``, ``bc-stabilizer``, ``monolithic``) train the algorithm their config's ``policy``
names in the registry (:mod:`buds.training.registry`).
"""

from buds.training.config import (
    KINDS,
    POLICY_KINDS,
    PRESETS,
    BCTrainConfig,
    KeypointTrainConfig,
    PolicyTrainConfig,
    RestabTrainConfig,
    TrainConfig,
    preset_config,
)
from buds.training.load import load_model
from buds.training.loop import TrainResult
from buds.training.registry import PolicySpec, get_policy, policy_names, register_policy


def run(config: TrainConfig) -> TrainResult:
    """Train the kind named by ``config.kind``: the kind's own ``run``, or the registered policy's ``train``.

    Raises:
        DatasetError: ``config.data`` has problems ``buds data validate`` reports; nothing is trained.
        TrainingError: the loss became NaN or inf; the run folder is not marked finished.
    """
    from buds.data.validate import require_valid

    require_valid(config.data)
    if isinstance(config, PolicyTrainConfig):
        return get_policy(config.policy).train(config)
    if config.kind in ("keypoint", "grasp"):
        from buds.training.keypoint import run as run_kind
    elif config.kind == "restab":
        from buds.training.restab import run as run_kind
    else:
        raise TypeError(f"{type(config).__name__} of kind {config.kind!r} is not a PolicyTrainConfig")
    return run_kind(config)


__all__ = [
    "KINDS",
    "POLICY_KINDS",
    "PRESETS",
    "BCTrainConfig",
    "KeypointTrainConfig",
    "PolicySpec",
    "PolicyTrainConfig",
    "RestabTrainConfig",
    "TrainConfig",
    "TrainResult",
    "get_policy",
    "load_model",
    "policy_names",
    "preset_config",
    "register_policy",
    "run",
]
