"""Scripted experts: an :class:`ActorExpert` acts from privileged simulator state (closed loop, seeded noise) in
the task's 3-D action space, starting from its pre-grasp. Episodes with it run through Algorithm 1 with oracle
parts: :func:`buds.runtime.scripted.run_scripted_episode`.
"""

from __future__ import annotations

import abc
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from buds.sim.env import BudsEnv


class ActorExpert(abc.ABC):
    """Scripted actor for one task.

    Args:
        rng: generator for the expert's noise (and any random choice).
        noise: standard deviation of Gaussian noise added to each action, as a fraction of the action's
            maximum magnitude (0 = a clean expert).

    Attributes:
        clean_action: the last action before its noise (DART-style labels: data collection executes the noisy
            action, so the demos visit off-course states, and records this one, the expert's correction).
    """

    def __init__(self, rng: np.random.Generator, noise: float = 0.0):
        self.rng, self.noise = rng, float(noise)
        self.clean_action = np.zeros(3)

    def reset(self, env: BudsEnv) -> None:
        """Called when the actor has just grasped (start of an acting segment)."""

    @abc.abstractmethod
    def action(self, env: BudsEnv) -> np.ndarray:
        """Next actor action (3,) in the task's action space, from simulator state."""

    def _noisy(self, a: np.ndarray, scale: float) -> np.ndarray:
        self.clean_action = np.clip(a, -scale, scale)
        if self.noise > 0:
            a = a + self.rng.normal(0.0, self.noise * scale, size=3)
        return np.clip(a, -scale, scale)
