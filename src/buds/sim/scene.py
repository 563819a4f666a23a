"""What a task may use of the environment that hosts it: the :class:`Scene` protocol.

:class:`~buds.sim.env.BudsEnv` implements it. Tasks are written against this protocol, not the environment class,
so the task interface does not depend on the environment that depends on it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import mujoco
import numpy as np

if TYPE_CHECKING:
    from buds.geometry.camera import CameraInfo
    from buds.sim.grasp import GraspManager


class Scene(Protocol):
    """The compiled workcell with a task's objects, as a task sees it.

    Attributes:
        model, data: the MuJoCo model and state (a task resolves ids in ``bind`` and reads ``data``).
        task: the task itself.
        grasp: the grasp welds (``grasp.held[arm]``: bodies the arm's gripper holds).
        arms: per-arm controllers (targets a task may set before ``step_targets``, e.g. a pre-grasp).
        steps: control steps taken since reset.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    task: Any  # the Task (not imported: the task module imports this one)
    grasp: GraspManager
    arms: dict[str, Any]
    steps: int

    def tcp_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (3,) and rotation (3, 3) of ``arm`` in the world."""

    def gripper_opening(self, arm: str) -> float:
        """Distance between the pads of ``arm``'s gripper (m)."""

    def camera(self, name: str) -> CameraInfo:
        """Intrinsics and extrinsics of a camera now."""

    def step_targets(self, grip: dict[str, bool] | None = None) -> dict[str, Any]:
        """One control step towards the arms' current targets."""
