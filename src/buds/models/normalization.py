"""Action and proprioception statistics of an acting policy, kept as buffers so they travel with the weights.

Actions map to [-1, 1] by per-dimension min/max; proprioception is z-scored. A network that mixes in
:class:`PolicyNormalization` and calls :meth:`~PolicyNormalization.register_normalization` in its constructor
gets the buffers ``action_min``, ``action_max``, ``proprio_mean``, ``proprio_std`` (top-level state-dict keys).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


class PolicyNormalization(nn.Module):
    """Mixin for policy networks: normalisation buffers and the maps to and from normalised units."""

    action_min: torch.Tensor
    action_max: torch.Tensor
    proprio_mean: torch.Tensor
    proprio_std: torch.Tensor

    def register_normalization(self, action_dim: int, proprio_dim: int) -> None:
        """Identity statistics for ``action_dim`` actions and ``proprio_dim`` proprio entries (fit them later)."""
        self.register_buffer("action_min", -torch.ones(action_dim))
        self.register_buffer("action_max", torch.ones(action_dim))
        self.register_buffer("proprio_mean", torch.zeros(proprio_dim))
        self.register_buffer("proprio_std", torch.ones(proprio_dim))

    def set_normalization(self, actions: np.ndarray, proprio: np.ndarray) -> None:
        """Fit statistics from all training ``actions`` (N, A) and ``proprio`` (N, P)."""
        a_min, a_max = actions.min(0), actions.max(0)
        span = np.maximum(a_max - a_min, 1e-6)  # constant dimensions map to 0
        mid = (a_max + a_min) / 2
        self.action_min.copy_(torch.as_tensor(mid - span / 2))
        self.action_max.copy_(torch.as_tensor(mid + span / 2))
        if self.proprio_mean.numel():
            self.proprio_mean.copy_(torch.as_tensor(proprio.mean(0)))
            self.proprio_std.copy_(torch.as_tensor(np.maximum(proprio.std(0), 1e-6)))

    def normalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """Raw actions (..., A) -> [-1, 1] over the training range."""
        return 2 * (actions - self.action_min) / (self.action_max - self.action_min) - 1

    def unnormalize_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """Normalised actions (..., A) -> raw action units."""
        return (actions + 1) / 2 * (self.action_max - self.action_min) + self.action_min

    def normalize_proprio(self, proprio: torch.Tensor) -> torch.Tensor:
        """Raw proprio (..., P) -> z-scores."""
        return (proprio - self.proprio_mean) / self.proprio_std
