"""The safety limits of the real-robot loop, in one frozen dataclass with conservative defaults.

They are read from the ``"limits"`` section of the run's config file (:mod:`buds.real.config`); any field left
out keeps its default. Every check that uses them is a small function of :mod:`buds.real.safety`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from buds.errors import ConfigError

ARMS = ("left", "right")
# World-frame box (m) each arm's TCP must stay in: a table in front of both bases (edit for your cell).
DEFAULT_WORKSPACE = {
    "left": ((-0.45, 0.15, 0.01), (0.25, 0.85, 0.6)),
    "right": ((-0.25, 0.15, 0.01), (0.45, 0.85, 0.6)),
}


@dataclass(frozen=True)
class SafetyLimits:
    """Limits every command is checked against before it reaches an arm.

    Attributes:
        control_period_s: one control step (the paper's 10 Hz).
        max_step_m: largest TCP translation of one step, from the last commanded target (and of one policy
            action); larger requests are refused, never scaled down.
        max_step_rad: largest TCP rotation of one step.
        max_speed_m_s: largest TCP speed, commanded (target vs measured TCP, per period: it also bounds how far
            the arm may lag behind its targets) or measured (``getActualTCPSpeed``).
        workspace_m: per arm, the world box ``(low, high)`` its TCP targets must lie in.
        min_arm_distance_m: smallest distance between the two arms' link skeletons (segments between the DH
            frame origins and the TCP); include the links' radii (≈ 0.06 m each on a UR16e) and a margin.
        watchdog_min_hz: RTDE watchdog frequency, set right after connecting; the controller stops an arm
            whose loop has not kicked it for ``1 / watchdog_min_hz`` s.
        max_frame_age_s: a camera frame older than this is stale: the arms hold still.
        max_state_age_s: a robot state (RTDE timestamp) that has not advanced for this long is stale: hold.
        max_hold_s: longest stale-data hold; after it both arms stop and the run ends.
        reconnect_tries: reconnect attempts after a lost RTDE connection before the run ends.
        approach_height_m: pre-grasp height above a grasp point.
        max_calibration_age_days: the start-up checklist refuses an older camera calibration.
        servo_lookahead_s: ``servoL`` lookahead time.
        servo_gain: ``servoL`` gain.
    """

    control_period_s: float = 0.1
    max_step_m: float = 0.01
    max_step_rad: float = 0.05
    max_speed_m_s: float = 0.25
    workspace_m: dict = field(default_factory=lambda: dict(DEFAULT_WORKSPACE))
    min_arm_distance_m: float = 0.10
    watchdog_min_hz: float = 5.0
    max_frame_age_s: float = 0.2
    max_state_age_s: float = 0.1
    max_hold_s: float = 1.0
    reconnect_tries: int = 3
    approach_height_m: float = 0.05
    max_calibration_age_days: float = 30.0
    servo_lookahead_s: float = 0.1
    servo_gain: float = 300.0

    def __post_init__(self) -> None:
        ranges = {
            "control_period_s": (0.002, 1.0),
            "max_step_m": (1e-4, 0.05),
            "max_step_rad": (1e-4, 0.3),
            "max_speed_m_s": (1e-3, 0.5),
            "min_arm_distance_m": (0.0, 1.0),
            "watchdog_min_hz": (0.5, 500.0),
            "max_frame_age_s": (0.01, 1.0),
            "max_state_age_s": (0.002, 1.0),
            "max_hold_s": (0.0, 10.0),
            "reconnect_tries": (0, 10),
            "approach_height_m": (0.0, 0.3),
            "max_calibration_age_days": (0.0, 3650.0),
            "servo_lookahead_s": (0.03, 0.2),
            "servo_gain": (100.0, 2000.0),
        }
        for name, (low, high) in ranges.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and low <= value <= high):
                raise ConfigError(f"limits.{name}={value!r}; allowed: {low} .. {high}")
        if self.watchdog_min_hz * self.control_period_s >= 1.0:
            raise ConfigError(
                f"limits.watchdog_min_hz={self.watchdog_min_hz} must be below the control rate "
                f"{1.0 / self.control_period_s:g} Hz, or every step would trip the watchdog"
            )
        if self.max_step_m / self.control_period_s > self.max_speed_m_s + 1e-12:
            raise ConfigError(
                f"limits.max_step_m={self.max_step_m} per {self.control_period_s} s is faster than "
                f"limits.max_speed_m_s={self.max_speed_m_s}; lower max_step_m or raise max_speed_m_s"
            )
        boxes = {}
        for arm in ARMS:
            if arm not in self.workspace_m:
                raise ConfigError(f"limits.workspace_m lacks arm {arm!r}; it needs one box per arm: {list(ARMS)}")
            low, high = (np.asarray(v, float).reshape(3) for v in self.workspace_m[arm])
            if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
                raise ConfigError(f"limits.workspace_m[{arm!r}]={self.workspace_m[arm]}: need finite low < high")
            boxes[arm] = (low, high)
        unknown = sorted(set(self.workspace_m) - set(ARMS))
        if unknown:
            raise ConfigError(f"limits.workspace_m has unknown arms {unknown}; valid arms: {list(ARMS)}")
        object.__setattr__(self, "workspace_m", boxes)

    def box(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """The world box ``(low, high)`` of ``arm`` (copies)."""
        low, high = self.workspace_m[arm]
        return low.copy(), high.copy()

    def to_dict(self) -> dict:
        """JSON-ready dict (the ``"limits"`` section of a config file)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "workspace_m"}
        out["workspace_m"] = {a: [lo.tolist(), hi.tolist()] for a, (lo, hi) in self.workspace_m.items()}
        return out
