"""Training: datasets over buds.data files, augmentation, the loop, checkpoints, one ``run`` per kind."""

from buds.training.config import (
    KINDS,
    PRESETS,
    BCTrainConfig,
    KeypointTrainConfig,
    RestabTrainConfig,
    TrainConfig,
    preset_config,
)
from buds.training.load import load_model
from buds.training.loop import TrainResult


def run(config: TrainConfig) -> TrainResult:
    """Train the kind named by ``config.kind`` (dispatches to the kind's own ``run``).

    Raises:
        DatasetError: ``config.data`` has problems ``buds data validate`` reports; nothing is trained.
        TrainingError: the loss became NaN or inf; the run folder is not marked finished.
    """
    from buds.data.validate import require_valid

    require_valid(config.data)
    if config.kind in ("keypoint", "grasp"):
        from buds.training.keypoint import run as run_kind
    elif config.kind == "restab":
        from buds.training.restab import run as run_kind
    else:
        from buds.training.bc import run as run_kind
    return run_kind(config)


__all__ = [
    "KINDS",
    "PRESETS",
    "BCTrainConfig",
    "KeypointTrainConfig",
    "RestabTrainConfig",
    "TrainConfig",
    "TrainResult",
    "load_model",
    "preset_config",
    "run",
]
