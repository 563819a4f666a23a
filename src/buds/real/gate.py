"""The checks one control step's commands pass, in order, before :class:`~buds.real.robot.URBimanualRobot`
sends them: fresh inputs (else hold still, and stop after ``limits.max_hold_s``), then each target (finite, step,
speed, workspace), then the distance between the arms at the controller's IK solution of the targets."""

from __future__ import annotations

import logging

import numpy as np

from buds.errors import SafetyError
from buds.real.cameras import Frame
from buds.real.clock import Clock
from buds.real.kinematics import skeleton_distance
from buds.real.limits import SafetyLimits
from buds.real.pose import rotation_angle
from buds.real.safety import (
    StaleDataError,
    check_arm_distance,
    check_finite,
    check_speed,
    check_step,
    check_workspace,
    is_fresh,
)

log = logging.getLogger(__name__)


class CommandGate:
    """Checks against ``limits``; remembers since when the inputs have been stale.

    Attributes:
        stale_since: when the inputs went stale (``None`` while fresh).
    """

    def __init__(self, limits: SafetyLimits, clock: Clock):
        self.L, self.clock = limits, clock
        self.stale_since: float | None = None

    def stale(self, readings: dict, frames: dict[str, Frame | None], obs_stamp: float | None) -> str:
        """Empty when every input is fresh, else what is stale: an arm's state (its controller timestamp has not
        advanced), a camera's newest frame, or the observation a policy action was computed from."""
        now, L = self.clock.now(), self.L
        for arm, r in readings.items():
            if not is_fresh(r.fresh_at_s, now, L.max_state_age_s):
                return f"{arm} arm state"
        for name, frame in frames.items():
            if frame is None or not is_fresh(frame.stamp_s, now, L.max_frame_age_s):
                return f"camera {name!r}"
        if obs_stamp is not None and not is_fresh(obs_stamp, now, L.max_frame_age_s):
            return "the observation the action was computed from"
        return ""

    def hold(self, why: str) -> None:
        """A step held on stale data.

        Raises:
            StaleDataError: stale for longer than ``limits.max_hold_s`` (the caller stops both arms).
        """
        now = self.clock.now()
        if self.stale_since is None:
            self.stale_since = now
            log.warning("holding still: %s", why)
        if now - self.stale_since > self.L.max_hold_s:
            raise StaleDataError(
                f"{why} stale for {now - self.stale_since:.2f} s (limits.max_hold_s={self.L.max_hold_s}); "
                f"both arms stopped"
            )

    def fresh_again(self) -> None:
        self.stale_since = None

    def check_target(self, arm: str, T: np.ndarray, reading, last_target: np.ndarray | None) -> None:
        """One arm's target ``T_world_tcp`` (4, 4): finite, a bounded step from the last target (or the measured
        TCP), commanded and measured speed, inside the arm's box.

        Raises:
            SafetyError: the first check it fails, naming the limit.
        """
        L, name = self.L, f"{arm} arm target"
        check_finite(name, T)
        ref = last_target if last_target is not None else reading.T_world_tcp
        check_step(name, T[:3, 3] - ref[:3, 3], rotation_angle(ref[:3, :3], T[:3, :3]), L.max_step_m, L.max_step_rad)
        commanded = float(np.linalg.norm(T[:3, 3] - reading.T_world_tcp[:3, 3]))
        check_speed(f"{name} (commanded)", commanded, L.control_period_s, L.max_speed_m_s)
        check_speed(
            f"{arm} arm (measured)", reading.speed_m_s * L.control_period_s, L.control_period_s, L.max_speed_m_s
        )
        check_workspace(name, T[:3, 3], *L.box(arm))

    def check_distance(self, arms: dict, targets: dict[str, np.ndarray], readings: dict) -> None:
        """The arms' link skeletons at the controller's IK solution of ``targets`` (arms without one stay)
        must stay ``limits.min_arm_distance_m`` apart, unless the step moves them apart.

        Raises:
            SafetyError: too close, or a target without an IK solution.
        """
        now_sk, next_sk = {}, {}
        for a, arm in arms.items():
            q = readings[a].q
            now_sk[a] = arm.skeleton_at(q)
            if a in targets:
                q_next = arm.ik(targets[a], q)
                if q_next is None:
                    raise SafetyError(f"{a} arm target {np.round(targets[a][:3, 3], 3).tolist()} m has no IK solution")
                next_sk[a] = arm.skeleton_at(q_next)
            else:
                next_sk[a] = now_sk[a]
        (a, b) = sorted(arms)
        before, after = skeleton_distance(now_sk[a], now_sk[b]), skeleton_distance(next_sk[a], next_sk[b])
        if after < before:  # moving apart is always allowed (a cell started too close can be backed out of)
            check_arm_distance(next_sk[a], next_sk[b], self.L.min_arm_distance_m)
