"""Train/validation split by episode: deterministic, evenly spaced, never splitting an episode."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def valid_episodes(episodes: Sequence, valid_fraction: float) -> set:
    """The episodes (from ``episodes``, in order) that form the validation split.

    ``round(n * valid_fraction)`` episodes, at least one when there are two or more, evenly spaced so that the
    split does not depend on collection order effects at the start or end. Deterministic: no randomness.
    """
    unique = list(dict.fromkeys(episodes))
    n = len(unique)
    if n < 2 or valid_fraction <= 0:
        return set()
    n_valid = min(n - 1, max(1, round(n * valid_fraction)))
    idx = np.linspace(0, n - 1, n_valid + 2)[1:-1].round().astype(int)
    return {unique[i] for i in idx}
