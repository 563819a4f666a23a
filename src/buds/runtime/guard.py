"""Checks of every command the runtime sends to a robot, robot-independent: finite, shaped, bounded, in the workspace.

A failed check raises :class:`~buds.errors.SafetyError` before anything moves. The per-step bounds are deliberately
loose (1 m and π rad per 10 Hz step, twenty and ten times the simulator's clip): they catch what cannot be meant as one
step (NaN, a 1e6 step, a wrongly scaled output), not a policy that is merely too fast, which the robot clips as it
always did (an untrained BC-RNN asks for 0.26 m). A robot adapter applies its own, tighter limits on top (the real
robot: :mod:`buds.real.limits`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buds.errors import ConfigError, SafetyError


@dataclass(frozen=True)
class CommandLimits:
    """Per-step bounds of the commands the loop sends.

    Attributes:
        max_step_m: largest |component| of a Δ position (m per 10 Hz step).
        max_step_rad: largest |component| of a Δ rotation (rad per step).
        max_gripper: largest |gripper command| (its sign opens or closes).
    """

    max_step_m: float = 1.0
    max_step_rad: float = float(np.pi)
    max_gripper: float = 10.0

    def __post_init__(self) -> None:
        for name in ("max_step_m", "max_step_rad", "max_gripper"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"CommandLimits.{name}={getattr(self, name)}; allowed: > 0")


def _array(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    if np.iscomplexobj(value):
        raise SafetyError(f"{what} refused: complex values {value!r}")
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise SafetyError(f"{what} refused: not numeric ({exc})") from exc
    if a.shape != shape:
        raise SafetyError(f"{what} refused: shape {a.shape}, expected {shape}")
    if not np.all(np.isfinite(a)):
        raise SafetyError(f"{what} refused: non-finite values {a.tolist()}")
    return a


def _bounded(a: np.ndarray, bound: float, unit: str, what: str) -> None:
    worst = float(np.max(np.abs(a))) if a.size else 0.0
    if worst > bound:
        raise SafetyError(f"{what} refused: a step of {worst:.3g} {unit} exceeds the per-step bound {bound:g} {unit}")


def check_point(point, low: np.ndarray, high: np.ndarray, what: str) -> np.ndarray:
    """A finite world point (3,) (m) inside the box ``low..high``."""
    p = _array(point, (3,), what)
    if np.any(p < low) or np.any(p > high):
        raise SafetyError(
            f"{what} refused: point {np.round(p, 3).tolist()} m is outside the workspace "
            f"{np.round(low, 3).tolist()}..{np.round(high, 3).tolist()}"
        )
    return p


def check_delta(action, space: str, limits: CommandLimits, what: str) -> np.ndarray:
    """A finite 3-D step in ``space`` (``"xyz"``: m, ``"rpy"``: rad) within the per-step bound."""
    a = _array(action, (3,), what)
    if space == "rpy":
        _bounded(a, limits.max_step_rad, "rad", what)
    else:
        _bounded(a, limits.max_step_m, "m", what)
    return a


def check_bimanual(action, limits: CommandLimits, what: str) -> np.ndarray:
    """A finite 14-D action (per arm: Δpos 3, Δrot 3, gripper 1) within the per-step bounds."""
    a = _array(action, (14,), what)
    for k in (0, 7):
        _bounded(a[k : k + 3], limits.max_step_m, "m", what)
        _bounded(a[k + 3 : k + 6], limits.max_step_rad, "rad", what)
        _bounded(a[k + 6 : k + 7], limits.max_gripper, "(gripper)", what)
    return a
