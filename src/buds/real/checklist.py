"""The start-up checklist of ``buds run-real``: what the operator confirms and what is checked automatically."""

from __future__ import annotations

from collections.abc import Callable

from buds.errors import SafetyError
from buds.real.calibration_file import CameraCalibration
from buds.real.config import RealConfig

OPERATOR_ITEMS = (
    "The emergency stop of each arm is within the operator's reach, and both were tested today",
    "The workspace is clear: no people inside the arms' reach, no loose objects but the task's",
)


def run_checklist(
    config: RealConfig,
    calibration: dict[str, CameraCalibration],
    ask: Callable[[str], bool],
    dry_run: bool = False,
) -> list[str]:
    """Go through the checklist; returns its lines (for the run's log).

    Args:
        ask: asks the operator one item, True when confirmed (in a dry run nobody is asked).

    Raises:
        SafetyError: an item not confirmed, a camera without calibration, or a calibration older than
            ``limits.max_calibration_age_days``.
    """
    lines = []
    for item in OPERATOR_ITEMS:
        if dry_run:
            lines.append(f"[dry run] {item}: not asked, no robot moves")
        elif ask(item):
            lines.append(f"[ok] {item}")
        else:
            raise SafetyError(f"start-up checklist: not confirmed: {item}")
    max_age = config.limits.max_calibration_age_days
    for name in config.cameras:
        if name not in calibration:
            raise SafetyError(f"camera {name!r} has no calibration in {config.calibration}; run `buds calibrate`")
        age = calibration[name].age_days()
        if age > max_age:
            raise SafetyError(
                f"camera {name!r} was calibrated {age:.1f} days ago, more than limits.max_calibration_age_days="
                f"{max_age:g}; run `buds calibrate` again (cameras and arms drift)"
            )
        lines.append(f"[ok] camera {name!r} calibrated {age:.1f} days ago ({calibration[name].method})")
    L = config.limits
    lines.append(
        f"[limits] step <= {L.max_step_m * 1e3:.0f} mm / {L.max_step_rad:.2f} rad, speed <= {L.max_speed_m_s} m/s, "
        f"arms >= {L.min_arm_distance_m * 1e3:.0f} mm apart, watchdog {L.watchdog_min_hz:g} Hz, frames <= "
        f"{L.max_frame_age_s * 1e3:.0f} ms old, hold <= {L.max_hold_s} s"
    )
    return lines
