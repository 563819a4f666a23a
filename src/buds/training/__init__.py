"""Training: datasets over buds.data files, augmentation, the loop, checkpoints, one ``run`` per kind.

The policy roles (``acting``, ``bc-stabilizer``, ``monolithic``) train the algorithm their config's ``policy``
names in the registry (:mod:`buds.training.registry`).
"""

from typing import TYPE_CHECKING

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

if TYPE_CHECKING:
    from buds.training.loop import TrainResult

# Imported on first use (PEP 562), so that the configs load without torch (``buds --help``, ``buds train --help``).
_LAZY = {
    "load_model": "buds.training.load",
    "TrainResult": "buds.training.loop",
    **{name: "buds.training.registry" for name in ("PolicySpec", "get_policy", "policy_names", "register_policy")},
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'buds.training' has no attribute {name!r}")


def run(config: TrainConfig) -> "TrainResult":
    """Train the kind named by ``config.kind``: the kind's own ``run``, or the registered policy's ``train``.

    Raises:
        DatasetError: ``config.data`` has problems ``buds data validate`` reports; nothing is trained.
        TrainingError: the loss became NaN or inf; the run folder is not marked finished.
    """
    from buds.data.validate import require_valid

    require_valid(config.data)
    if isinstance(config, PolicyTrainConfig):
        from buds.training.registry import get_policy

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
