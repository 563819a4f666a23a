"""Evaluation seeds: every training seed (collection, annotation, demos) lies below :data:`TRAIN_SEED_LIMIT`;
evaluation trial ``i`` uses seed ``EVAL_SEED_BASE + offset + i``, so evaluation never sees a training scene.
The constants live in :mod:`buds.seeds` (with the collection's seed blocks); this module adds checks.
"""

from __future__ import annotations

from buds.errors import ConfigError
from buds.seeds import EVAL_SEED_BASE

TRAIN_SEED_LIMIT = EVAL_SEED_BASE


def eval_seed(trial: int, offset: int = 0) -> int:
    """Environment seed of evaluation trial ``trial`` (0-based) with ``offset`` (``--seed-offset``)."""
    if trial < 0 or offset < 0:
        raise ConfigError(f"eval_seed(trial={trial}, offset={offset}); both must be >= 0")
    return EVAL_SEED_BASE + offset + trial


def eval_seeds(trials: int, offset: int = 0) -> list[int]:
    """Seeds of ``trials`` evaluation trials."""
    return [eval_seed(i, offset) for i in range(trials)]


def check_train_seed(seed: int) -> int:
    """Return ``seed`` if it is a valid training seed (0 <= seed < TRAIN_SEED_LIMIT).

    Raises:
        ConfigError: the seed would overlap the evaluation range.
    """
    if not 0 <= seed < TRAIN_SEED_LIMIT:
        raise ConfigError(
            f"training seed {seed} outside [0, {TRAIN_SEED_LIMIT}); seeds from {EVAL_SEED_BASE} on are for evaluation"
        )
    return seed
