"""Gymnasium registration of the buds environments (``buds/<Task>-v0``), one per registered task.

Registered when :mod:`buds` is imported: ``import buds; gymnasium.make("buds/Workcell-v0")``, or in one string
``gymnasium.make("buds:buds/Workcell-v0")``. A task registered later (``$BUDS_TASK_MODULES``, a user's module)
gets its id from :func:`register_envs` called again.
"""

from __future__ import annotations

import gymnasium as gym

from buds.sim.task import env_id, task_names


def env_ids() -> dict[str, str]:
    """Gymnasium id -> task name, for every registered task."""
    return {env_id(name): name for name in task_names()}


def register_envs() -> None:
    """Register every buds environment id with gymnasium (idempotent)."""
    for eid, task in env_ids().items():
        if eid not in gym.registry:
            gym.register(
                id=eid,
                entry_point="buds.sim.env:BudsEnv",
                kwargs={"task": task},
                max_episode_steps=None,
                disable_env_checker=False,
            )
