"""The safety checks of the real-robot loop, each one small function that raises or answers.

Order matters and :meth:`buds.real.robot.URBimanualRobot` keeps it: a command is checked for non-finite values
first (before anything could clamp a NaN into range), then its step size, its speed, its workspace box and the
distance between the arms, and only then sent. Stale data makes the arms hold still; a protective or emergency
stop ends the run and is never unlocked by software.
"""

from __future__ import annotations

import numpy as np

from buds.errors import SafetyError
from buds.real.kinematics import skeleton_distance

# UR safety modes (RTDE ``safety_mode``), as ur-rtde's getSafetyMode() returns them.
SAFETY_MODES = {
    1: "normal",
    2: "reduced",
    3: "protective stop",
    4: "recovery",
    5: "safeguard stop",
    6: "system emergency stop",
    7: "robot emergency stop",
    8: "violation",
    9: "fault",
}
RUNNABLE_SAFETY_MODES = (1, 2)


class ProtectiveStopError(SafetyError):
    """An arm is in a protective, safeguard or emergency stop (or a fault); the run ends, nothing unlocks it."""


class StaleDataError(SafetyError):
    """Camera frames or robot state stayed stale longer than ``limits.max_hold_s``; both arms were stopped."""


class ConnectionLostError(SafetyError):
    """An arm's RTDE connection is gone and reconnecting failed."""


def check_finite(name: str, value) -> np.ndarray:
    """``value`` as a float array; refuses NaN or infinite entries (before any clamp could hide them).

    Raises:
        SafetyError: a non-finite entry, naming the command.
    """
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise SafetyError(f"{name} {np.asarray(value).tolist()} is not finite; refused, the arm does not move")
    return arr


def check_step(name: str, delta_m: np.ndarray, delta_rad: float, max_step_m: float, max_step_rad: float) -> None:
    """Refuse a step longer than ``max_step_m`` or turning more than ``max_step_rad``.

    Raises:
        SafetyError: naming the step, the size and the limit (``limits.max_step_m`` / ``max_step_rad``).
    """
    dist = float(np.linalg.norm(delta_m))
    if dist > max_step_m + 1e-9:
        raise SafetyError(
            f"{name}: step of {dist * 1e3:.1f} mm exceeds limits.max_step_m={max_step_m * 1e3:.1f} mm; refused"
        )
    if abs(delta_rad) > max_step_rad + 1e-9:
        raise SafetyError(
            f"{name}: rotation of {delta_rad:.3f} rad exceeds limits.max_step_rad={max_step_rad}; refused"
        )


def check_speed(name: str, distance_m: float, period_s: float, max_speed_m_s: float) -> None:
    """Refuse a speed (``distance_m`` per ``period_s``) above ``max_speed_m_s``; for the commanded speed (target
    against the measured TCP) and the measured one (``getActualTCPSpeed``).

    Raises:
        SafetyError: naming the speed and ``limits.max_speed_m_s``.
    """
    speed = float(distance_m) / float(period_s)
    if speed > max_speed_m_s + 1e-9:
        raise SafetyError(f"{name}: {speed:.3f} m/s exceeds limits.max_speed_m_s={max_speed_m_s} m/s")


def check_workspace(name: str, point_world: np.ndarray, low: np.ndarray, high: np.ndarray) -> None:
    """Refuse a TCP target outside the arm's world box.

    Raises:
        SafetyError: the point, the box, and which config field to change.
    """
    p = np.asarray(point_world, float)
    if np.any(p < low) or np.any(p > high):
        raise SafetyError(
            f"{name}: target {np.round(p, 3).tolist()} m is outside the workspace box "
            f"{np.round(low, 3).tolist()}..{np.round(high, 3).tolist()} (limits.workspace_m); refused"
        )


def check_arm_distance(skeleton_a: np.ndarray, skeleton_b: np.ndarray, min_distance_m: float) -> float:
    """Refuse arm configurations whose link skeletons (N, 3) come closer than ``min_distance_m``; returns the
    distance.

    Raises:
        SafetyError: the distance and ``limits.min_arm_distance_m``.
    """
    d = skeleton_distance(skeleton_a, skeleton_b)
    if d < min_distance_m:
        raise SafetyError(
            f"the arms' links would come {d * 1e3:.0f} mm apart, closer than "
            f"limits.min_arm_distance_m={min_distance_m * 1e3:.0f} mm; refused"
        )
    return d


def is_fresh(stamp_s: float | None, now_s: float, max_age_s: float) -> bool:
    """Whether data stamped ``stamp_s`` (same clock as ``now_s``) is at most ``max_age_s`` old."""
    return stamp_s is not None and np.isfinite(stamp_s) and now_s - stamp_s <= max_age_s


def check_safety_mode(arm: str, safety_mode: int, emergency: bool, protective: bool) -> None:
    """Refuse to go on unless the arm's controller is in a normal or reduced safety mode.

    Raises:
        ProtectiveStopError: naming the arm and the mode, and saying that the operator must clear it.
    """
    if emergency or protective or int(safety_mode) not in RUNNABLE_SAFETY_MODES:
        mode = (
            "emergency stop"
            if emergency
            else ("protective stop" if protective else SAFETY_MODES.get(int(safety_mode), f"mode {safety_mode}"))
        )
        raise ProtectiveStopError(
            f"{arm} arm is in {mode}: the run ends here. Find the cause, clear it on the teach pendant "
            f"(buds never unlocks a stop), then start a new run"
        )
