"""What :class:`~buds.runtime.roles.Roles` needs of two arms: Cartesian control one 10 Hz step at a time.

The simulated workcell implements it (:class:`buds.sim.arms.SimArms`); an RTDE backend can implement it next, and
then runs the same role motions (approach, descend, close, lift, park) as the simulator.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from buds.taskspec import TaskSpec

ARMS = ("left", "right")  # physical arms, in the order of the 14-D action


@runtime_checkable
class Arms(Protocol):
    """Two arms with grippers, commanded by Δ TCP poses.

    Attributes:
        spec: the task the arms are set up for (which arm stabilizes, grasp orientations, carry and park poses).
        max_dpos_m, max_drot_rad: the largest Δ position / Δ rotation one control step may command.
    """

    spec: TaskSpec
    max_dpos_m: float
    max_drot_rad: float

    def command(self, action14: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any], bool]:
        """One control step: per arm (``left`` then ``right``) Δ position (3,) m, Δ rotation (3,) axis-angle rad,
        gripper (> 0 closes). Returns the observation, an info dict and whether the episode is over."""

    def target_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """The commanded TCP target: position (3,) and rotation (3, 3), world."""

    def tcp_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """The measured TCP pose: position (3,) and rotation (3, 3), world."""

    def unreachable(self, arm: str) -> bool:
        """Whether the last step's target for ``arm`` could not be reached."""

    def holding(self, arm: str) -> bool:
        """Whether ``arm``'s gripper holds something."""

    def let_go(self, arm: str) -> None:
        """Release whatever ``arm``'s gripper holds, now (the next steps open it)."""

    def hold(self, arm: str, on: bool) -> None:
        """Switch ``arm``'s non-compliant hold mode (keep its TCP, and what it grasps, fixed under load)."""
