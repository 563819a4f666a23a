"""Cartesian control of one arm at 10 Hz: a TCP target reached along a linear path through IK, and a hold mode.

Each control step the target moves by the commanded Δ (clipped to the per-step limits and the workspace box);
the path from the previous target to the new one is cut into waypoints, each solved by IK and sent to the joint
servos for its share of the physics steps. In **hold** mode the controller adds an integral correction that
cancels the deflection an external load causes, so the held point stays put (non-compliant, as the paper's
RTDE controller).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds.geometry.rotations import axis_angle_to_matrix, slerp_matrix
from buds.sim.ik import ArmKinematics
from buds.sim.workcell import WORKSPACE_HIGH, WORKSPACE_LOW

MAX_DPOS_M = 0.05  # per control step (0.5 m/s at 10 Hz)
MAX_DROT_RAD = 0.3  # per control step
HOLD_GAIN = 0.5  # fraction of the TCP error added to the integral each waypoint in hold mode
HOLD_MAX_CORRECTION_M = 0.02


@dataclass
class StepReport:
    """What happened to one arm's command in a control step (goes into ``info``)."""

    clipped_workspace: bool = False
    unreachable: bool = False
    pos_err_m: float = 0.0
    rot_err_rad: float = 0.0

    def as_dict(self) -> dict:
        return {
            "clipped_workspace": self.clipped_workspace,
            "unreachable": self.unreachable,
            "ik_pos_err_m": self.pos_err_m,
            "ik_rot_err_rad": self.rot_err_rad,
        }


class ArmController:
    """Target pose, IK and hold state of one arm."""

    def __init__(self, kinematics: ArmKinematics, q_home: np.ndarray):
        self.kin = kinematics
        self.q_home = np.asarray(q_home, dtype=float)
        self.reset()

    def reset(self, q: np.ndarray | None = None) -> None:
        self.q_cmd = (self.q_home if q is None else np.asarray(q, dtype=float)).copy()
        self.target_pos, self.target_rot = self.kin.forward(self.q_cmd)
        self._start_pos, self._start_rot = self.target_pos.copy(), self.target_rot.copy()
        self.holding = False
        self._hold_integral = np.zeros(3)

    def set_target(self, pos: np.ndarray, rot: np.ndarray) -> StepReport:
        """Set an absolute target (clipped to the workspace box); returns what was clipped."""
        report = StepReport()
        clipped = np.clip(pos, WORKSPACE_LOW, WORKSPACE_HIGH)
        report.clipped_workspace = bool(np.any(clipped != pos))
        self.target_pos, self.target_rot = clipped, rot.copy()
        return report

    def finish_step(self) -> None:
        """The step's path has been run: the next one starts at the current target."""
        self._start_pos, self._start_rot = self.target_pos.copy(), self.target_rot.copy()

    def command_delta(self, dpos: np.ndarray, drot: np.ndarray) -> StepReport:
        """Move the target by ``dpos`` (world, m) and ``drot`` (world axis-angle, rad)."""
        return self.set_target(self.target_pos + dpos, axis_angle_to_matrix(drot) @ self.target_rot)

    def hold(self, on: bool = True) -> None:
        """Enter or leave the non-compliant hold mode at the current target."""
        self.holding = on
        self._hold_integral = np.zeros(3)

    def waypoint(self, fraction: float, tcp_pos_measured: np.ndarray, report: StepReport) -> np.ndarray:
        """Joint command for the waypoint ``fraction`` ∈ (0, 1] of the way along this step's linear path."""
        pos = self._start_pos + fraction * (self.target_pos - self._start_pos)
        rot = slerp_matrix(self._start_rot, self.target_rot, fraction)
        if self.holding:
            self._hold_integral += HOLD_GAIN * (self.target_pos - tcp_pos_measured)
            norm = np.linalg.norm(self._hold_integral)
            if norm > HOLD_MAX_CORRECTION_M:
                self._hold_integral *= HOLD_MAX_CORRECTION_M / norm
            pos = pos + self._hold_integral
        result = self.kin.solve(self.q_cmd, pos, rot, max_iters=8)
        if not result.converged(pos_tol_m=1e-3, rot_tol_rad=np.deg2rad(0.5)):
            result = self.kin.solve(result.q, pos, rot, max_iters=40)  # a big step: give it more iterations
        if result.converged(pos_tol_m=2e-3, rot_tol_rad=np.deg2rad(1.0)):
            self.q_cmd = result.q
        else:
            # Unreachable: stop at the last reachable waypoint and make it the target, so the command never
            # runs away; the residual is reported.
            report.unreachable = True
            self.target_pos, self.target_rot = self.kin.forward(self.q_cmd)
            self._start_pos, self._start_rot = self.target_pos.copy(), self.target_rot.copy()
            if self.holding:
                self.target_pos = self.target_pos - self._hold_integral
        report.pos_err_m = max(report.pos_err_m, result.pos_err_m)
        report.rot_err_rad = max(report.rot_err_rad, result.rot_err_rad)
        return self.q_cmd


def clip_delta(dpos: np.ndarray, drot: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Limit a Δ command to the per-step maxima (by norm); returns the clipped pair and whether it was clipped."""
    clipped = False
    n = np.linalg.norm(dpos)
    if n > MAX_DPOS_M:
        dpos, clipped = dpos * (MAX_DPOS_M / n), True
    n = np.linalg.norm(drot)
    if n > MAX_DROT_RAD:
        drot, clipped = drot * (MAX_DROT_RAD / n), True
    return dpos, drot, clipped
