"""Roles run on any Arms: here ideal arms with no simulator, as an RTDE backend would provide."""

from __future__ import annotations

import numpy as np

from buds.runtime.arms import ARMS, Arms
from buds.runtime.roles import APPROACH_HEIGHT_M, Roles
from buds.taskspec import R_DOWN, TaskSpec


class Spec(TaskSpec):
    name = "ideal"


class IdealArms:
    """TCPs that reach every commanded step; a closing gripper below 5 cm holds something."""

    max_dpos_m, max_drot_rad = 0.05, 0.3

    def __init__(self):
        self.spec = Spec()
        self.pos = {"left": np.array([-0.3, 0.3, 0.3]), "right": np.array([0.3, 0.3, 0.3])}
        self.rot = {arm: R_DOWN.copy() for arm in ARMS}
        self.closed = dict.fromkeys(ARMS, False)
        self.held = dict.fromkeys(ARMS, False)
        self.hold_mode = dict.fromkeys(ARMS, False)
        self.commands: list[np.ndarray] = []

    def command(self, action14):
        a = np.asarray(action14, float)
        self.commands.append(a)
        for k, arm in enumerate(ARMS):
            self.pos[arm] = self.pos[arm] + a[7 * k : 7 * k + 3]
            closing = a[7 * k + 6] > 0
            self.held[arm] = self.held[arm] or (closing and not self.closed[arm] and self.pos[arm][2] < 0.05)
            self.closed[arm] = closing
        return {}, {}, False

    def target_pose(self, arm):
        return self.pos[arm].copy(), self.rot[arm].copy()

    def tcp_pose(self, arm):
        return self.target_pose(arm)

    def unreachable(self, arm):
        return False

    def holding(self, arm):
        return self.held[arm]

    def let_go(self, arm):
        self.held[arm] = False

    def hold(self, arm, on):
        self.hold_mode[arm] = on


def test_hold_approaches_from_above_descends_closes_and_holds():
    arms = IdealArms()
    assert isinstance(arms, Arms)
    roles = Roles(arms)
    point = np.array([0.0, 0.5, 0.02])
    result = roles.hold(point)
    assert result.success and arms.hold_mode["left"] and arms.held["left"]
    np.testing.assert_allclose(arms.pos["left"], point, atol=1e-6)
    heights = [c for c in arms.commands if np.linalg.norm(c[:3]) > 0]
    assert all(np.linalg.norm(c[:3]) <= arms.max_dpos_m for c in heights)  # every step within the arms' limit
    above = point + [0, 0, APPROACH_HEIGHT_M]
    path = np.cumsum([c[:3] for c in arms.commands], axis=0) + np.array([-0.3, 0.3, 0.3])
    assert np.min(np.linalg.norm(path - above, axis=1)) < 1e-6  # it passed through the pre-grasp above the point
    roles.release()
    assert not arms.hold_mode["left"] and not arms.held["left"]
    np.testing.assert_allclose(arms.pos["left"], arms.spec.park_position("left"), atol=1e-6)
