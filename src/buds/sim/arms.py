"""The simulated workcell as :class:`~buds.runtime.arms.Arms` (what the role motions drive)."""

from __future__ import annotations

from typing import Any

import numpy as np

from buds.sim.controller import MAX_DPOS_M, MAX_DROT_RAD
from buds.sim.env import BudsEnv


class SimArms:
    """The two arms of a reset :class:`BudsEnv`, through its 14-D action and its grasp welds."""

    max_dpos_m = MAX_DPOS_M
    max_drot_rad = MAX_DROT_RAD

    def __init__(self, env: BudsEnv):
        self.env = env
        self.spec = env.task
        self._info: dict[str, Any] = {}

    def command(self, action14: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
        obs, _, terminated, truncated, info = self.env.step(action14)
        self._info = info
        return obs, info, bool(terminated or truncated)

    def target_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        ctl = self.env.arms[arm]
        return ctl.target_pos.copy(), ctl.target_rot.copy()

    def tcp_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        return self.env.tcp_pose(arm)

    def unreachable(self, arm: str) -> bool:
        return bool(self._info.get("arms", {}).get(arm, {}).get("unreachable", False))

    def holding(self, arm: str) -> bool:
        return bool(self.env.grasp.held[arm])

    def let_go(self, arm: str) -> None:
        self.env.grasp.release(self.env.data, arm)

    def hold(self, arm: str, on: bool) -> None:
        self.env.hold(arm, on)
