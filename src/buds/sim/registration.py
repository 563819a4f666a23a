"""Gymnasium registration of the buds environments (``buds/<Task>-v0``).

Registered when :mod:`buds` is imported: ``import buds; gymnasium.make("buds/Workcell-v0")``, or in one string
``gymnasium.make("buds:buds/Workcell-v0")``.
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "buds/Workcell-v0": "workcell",
    "buds/PepperGrinder-v0": "pepper_grinder",
    "buds/JacketZip-v0": "jacket_zip",
    "buds/MarkerCap-v0": "marker_cap",
    "buds/CutVegetable-v0": "cut_vegetable",
}


def register_envs() -> None:
    """Register every buds environment id with gymnasium (idempotent)."""
    for env_id, task in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="buds.sim.env:BudsEnv",
                kwargs={"task": task},
                max_episode_steps=None,
                disable_env_checker=False,
            )
