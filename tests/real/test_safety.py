"""Each safety check of the real-robot loop on its own, and the limits / config files they come from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from buds.errors import ConfigError, SafetyError
from buds.real import kinematics, safety
from buds.real.config import RealConfig, load_config
from buds.real.limits import SafetyLimits
from buds.real.pose import matrix_to_pose, matrix_to_rotvec, pose_to_matrix, rotvec_to_matrix, step_towards


def test_check_finite_refuses_nan_and_inf_before_anything_else():
    assert safety.check_finite("a", [0.0, 1.0]).tolist() == [0.0, 1.0]
    for bad in ([np.nan, 0.0], [0.0, np.inf], [-np.inf]):
        with pytest.raises(SafetyError, match="not finite"):
            safety.check_finite("a", bad)


def test_check_step_refuses_long_or_turning_steps_without_scaling():
    safety.check_step("a", np.array([0.006, 0.0, 0.008]), 0.0, 0.01, 0.05)  # exactly 10 mm
    with pytest.raises(SafetyError, match="10.1 mm exceeds limits.max_step_m=10.0 mm"):
        safety.check_step("a", np.array([0.0101, 0.0, 0.0]), 0.0, 0.01, 0.05)
    with pytest.raises(SafetyError, match="max_step_rad"):
        safety.check_step("a", np.zeros(3), 0.06, 0.01, 0.05)


def test_check_speed():
    safety.check_speed("a", 0.025, 0.1, 0.25)
    with pytest.raises(SafetyError, match="0.300 m/s exceeds limits.max_speed_m_s"):
        safety.check_speed("a", 0.03, 0.1, 0.25)


def test_check_workspace():
    low, high = np.zeros(3), np.ones(3)
    safety.check_workspace("a", [0.5, 0.5, 0.5], low, high)
    for p in ([-0.01, 0.5, 0.5], [0.5, 1.01, 0.5], [0.5, 0.5, -1e-6]):
        with pytest.raises(SafetyError, match="outside the workspace box"):
            safety.check_workspace("a", p, low, high)


def test_segment_distance_against_brute_force():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 201)
    for _ in range(20):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        a = p0 + t[:, None] * (p1 - p0)
        b = q0 + t[:, None] * (q1 - q0)
        brute = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
        assert kinematics.segment_distance(p0, p1, q0, q1) == pytest.approx(brute, abs=2e-2 * max(1, brute))
        assert kinematics.segment_distance(p0, p1, q0, q1) <= brute + 1e-9


def test_arm_distance_refuses_links_closer_than_the_limit():
    a = np.array([[0.0, 0, 0], [0, 0, 1.0]])
    b = np.array([[0.2, 0, 0], [0.2, 0, 1.0]])
    assert safety.check_arm_distance(a, b, 0.1) == pytest.approx(0.2)
    with pytest.raises(SafetyError, match="200 mm apart, closer than limits.min_arm_distance_m=250 mm"):
        safety.check_arm_distance(a, b, 0.25)


def test_freshness():
    assert safety.is_fresh(10.0, 10.2, 0.2)
    assert not safety.is_fresh(10.0, 10.21, 0.2)
    assert not safety.is_fresh(None, 10.0, 0.2)


def test_safety_mode_refuses_stops_and_says_how_to_clear_them():
    safety.check_safety_mode("left", 1, False, False)
    for mode, em, pr, word in (
        (3, False, True, "protective stop"),
        (7, True, False, "emergency stop"),
        (5, False, False, "safeguard stop"),
    ):
        with pytest.raises(safety.ProtectiveStopError, match=word) as info:
            safety.check_safety_mode("left", mode, em, pr)
        assert "teach pendant" in str(info.value)


def test_kinematics_fk_ik_round_trip():
    T_ft = pose_to_matrix([0, 0, 0.16, 0, 0, 0])
    q = np.array([-1.09, -1.91, 2.07, -1.72, -1.57, -1.09])
    T = kinematics.tcp(q, T_ft)
    q2 = kinematics.inverse(T, q + 0.05, T_ft)
    assert q2 is not None
    np.testing.assert_allclose(kinematics.tcp(q2, T_ft), T, atol=2e-4)
    far = T.copy()
    far[0, 3] += 3.0  # beyond a UR16e's reach
    assert kinematics.inverse(far, q, T_ft) is None


def test_pose_round_trip_and_bounded_steps():
    rng = np.random.default_rng(1)
    for _ in range(10):
        r = rng.normal(size=3)
        r *= min(1.0, 3.0 / np.linalg.norm(r))
        np.testing.assert_allclose(matrix_to_rotvec(rotvec_to_matrix(r)), r, atol=1e-9)
        p = np.concatenate([rng.normal(size=3), r])
        np.testing.assert_allclose(matrix_to_pose(pose_to_matrix(p)), p, atol=1e-9)
    a, b = np.eye(4), pose_to_matrix([0.1, 0, 0, 0, 0, 0.2])
    s = step_towards(a, b, 0.01, 0.05)
    assert np.linalg.norm(s[:3, 3]) == pytest.approx(0.01)  # translation binds: 1/10 of the way
    assert np.linalg.norm(matrix_to_rotvec(s[:3, :3])) == pytest.approx(0.02)  # the same fraction of the turn


def test_limits_validate_with_the_field_and_range():
    with pytest.raises(ConfigError, match=r"limits.max_step_m=0.2; allowed: 0.0001 .. 0.05"):
        SafetyLimits(max_step_m=0.2)
    with pytest.raises(ConfigError, match="watchdog_min_hz"):
        SafetyLimits(watchdog_min_hz=20.0)
    with pytest.raises(ConfigError, match="faster than"):
        SafetyLimits(max_step_m=0.04, max_speed_m_s=0.2)
    with pytest.raises(ConfigError, match="lacks arm 'right'"):
        SafetyLimits(workspace_m={"left": ((0, 0, 0), (1, 1, 1))})
    with pytest.raises(ConfigError, match="need finite low < high"):
        SafetyLimits(workspace_m={"left": ((0, 0, 0), (1, 1, 1)), "right": ((0, 0, 1), (1, 1, 0))})


def test_config_file_round_trip_and_unknown_keys(tmp_path):
    path = tmp_path / "real.json"
    raw = RealConfig().to_dict()
    raw["limits"]["max_step_m"] = 0.005
    path.write_text(json.dumps(raw))
    config = load_config(path)
    assert config.limits.max_step_m == 0.005 and config.limits.max_hold_s == SafetyLimits().max_hold_s
    assert config.calibration == str(tmp_path / "calibration.json")
    raw["limits"]["max_stepm"] = 0.01
    path.write_text(json.dumps(raw))
    with pytest.raises(ConfigError, match=r"limits: unknown keys \['max_stepm'\]; valid keys: \[.*'max_step_m'"):
        load_config(path)
    with pytest.raises(ConfigError, match="--print-config"):
        load_config(tmp_path / "missing.json")


def test_default_cell_starts_clear_of_the_distance_limit():
    config = RealConfig()
    sk = [
        kinematics.skeleton(
            np.array(config.arms[a].home_q),
            pose_to_matrix(config.arms[a].T_world_base),
            pose_to_matrix(config.arms[a].tcp_offset),
        )
        for a in ("left", "right")
    ]
    assert kinematics.skeleton_distance(*sk) > config.limits.min_arm_distance_m
