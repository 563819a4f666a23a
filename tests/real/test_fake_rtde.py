"""The fake UR controller fails the way ur-rtde does, and the backend's arms react to it."""

from __future__ import annotations

import numpy as np
import pytest

from buds.errors import SafetyError
from buds.real.clock import SimulatedClock
from buds.real.fake_rtde import FakeCell
from buds.real.safety import ConnectionLostError, ProtectiveStopError

HOME = [-1.0921, -1.9116, 2.0651, -1.7243, -1.5708, -1.0921]
TCP = [0, 0, 0.16, 0, 0, 0]


@pytest.fixture
def fake():
    return FakeCell({"ip": HOME}, {"ip": TCP}, SimulatedClock())


def test_lost_connection_raises_runtime_error_until_reconnect(fake):
    c, r = fake.control("ip"), fake.receive("ip")
    fake.drop_connection("ip")
    assert not c.isConnected()
    with pytest.raises(RuntimeError):
        c.servoL(r._s.tcp_pose(), 0.1, 0.5, 0.1, 0.1, 300)
    with pytest.raises(RuntimeError):
        r.getActualTCPPose()
    assert c.reconnect() and r.reconnect()
    assert r.getActualTCPPose()


def test_watchdog_trips_after_its_period_and_motion_is_refused(fake):
    c, r = fake.control("ip"), fake.receive("ip")
    c.setWatchdog(5.0)
    fake.clock.advance(0.15)
    c.kickWatchdog()
    fake.clock.advance(0.19)
    assert c.isProgramRunning()
    fake.clock.advance(0.02)
    assert not c.isProgramRunning() and fake.arms["ip"].watchdog_tripped_at == pytest.approx(1000.15 + 0.2)
    pose = r.getActualTCPPose()
    assert c.servoL(pose, 0.1, 0.5, 0.1, 0.1, 300) is False


def test_protective_stop_refuses_motion_until_unlocked(fake):
    c, r = fake.control("ip"), fake.receive("ip")
    fake.protective_stop("ip")
    assert r.isProtectiveStopped() and r.getSafetyMode() == 3
    assert c.servoL(r.getActualTCPPose(), 0.1, 0.5, 0.1, 0.1, 300) is False


def test_arm_reports_the_watchdog_and_the_stop(tmp_path):
    from .cell import Cell

    c = Cell(tmp_path)
    arm = c.robot.arms["right"]
    c.clock.advance(1.0)
    with pytest.raises(SafetyError, match="watchdog"):
        arm.check_safety()
    c2 = Cell(tmp_path)
    c2.fake.protective_stop(c2.ip("actor"))
    with pytest.raises(ProtectiveStopError):
        c2.robot.arms["right"].check_safety()


def test_reconnect_gives_up_after_the_configured_tries(tmp_path):
    from .cell import Cell

    c = Cell(tmp_path)
    arm = c.robot.arms["right"]
    state = c.arm("actor")

    def refuse():
        raise RuntimeError("no route to host")

    arm.control.reconnect = refuse
    state.connected = False
    with pytest.raises(ConnectionLostError, match="3 reconnects failed"):
        arm.reconnect()


def test_backend_act_refuses_a_nan_by_itself(cell):
    before = len(cell.sent("actor"))
    with pytest.raises(SafetyError, match="not finite"):
        cell.robot.act(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(SafetyError, match="exceeds limits.max_step_m"):
        cell.robot.act(np.array([0.0, 0.02, 0.0]))
    assert len(cell.sent("actor")) == before
    cell.robot.act(np.array([0.0, 0.0, -0.005]))
    assert len(cell.sent("actor")) == before + 1


def test_arms_may_not_come_closer_than_the_limit(cell):
    # drive the actor towards the stabilizer: it is refused before the links get within the limit
    with pytest.raises(SafetyError, match="min_arm_distance_m"):
        for _ in range(40):
            cell.robot.act(np.array([-0.01, 0.0, 0.0]))
    from buds.real.kinematics import skeleton_distance

    arms = cell.robot.arms
    r = {a: arms[a].read() for a in arms}
    d = skeleton_distance(arms["left"].skeleton_at(r["left"].q), arms["right"].skeleton_at(r["right"].q))
    assert d >= cell.config.limits.min_arm_distance_m


def test_fake_interfaces_use_ur_rtde_names():
    """Where ur-rtde is installed (the ``[real]`` extra), every public method of the fakes exists on the real
    interfaces (checked against 1.6.5 when this was written)."""
    rtde_control = pytest.importorskip("rtde_control")
    rtde_receive = pytest.importorskip("rtde_receive")
    from buds.real.fake_rtde import FakeRTDEControl, FakeRTDEReceive

    for fake, real in (
        (FakeRTDEControl, rtde_control.RTDEControlInterface),
        (FakeRTDEReceive, rtde_receive.RTDEReceiveInterface),
    ):
        names = [n for n in dir(fake) if not n.startswith("_")]
        assert [n for n in names if not hasattr(real, n)] == []


def test_park_lets_go_and_goes_home(cell):
    from buds.real import kinematics

    assert cell.robot.hold(np.array([-0.1, 0.5, 0.05])).success
    result = cell.robot.park("stabilizer")
    arm = cell.robot.arms["left"]
    home = arm.T_world_base @ kinematics.tcp(np.asarray(arm.config.home_q), arm.T_flange_tcp)
    assert result.success and cell.arm("stabilizer").gripper_pos == 0
    np.testing.assert_allclose(arm.read().T_world_tcp[:3, 3], home[:3, 3], atol=1.5e-3)


def test_connect_refuses_an_arm_far_from_home_and_steps_a_near_one_home(tmp_path):
    from buds.errors import SafetyError
    from buds.real import kinematics

    from .cell import Cell

    def displaced(cell, dx):
        s = cell.arm("actor")
        T = kinematics.tcp(s.q, s.T_flange_tcp)
        T[0, 3] += dx
        s.q = kinematics.inverse(T, s.q, s.T_flange_tcp)

    c = Cell(tmp_path)
    displaced(c, 0.05)
    c.robot.connect()  # 5 cm away: stepped home, 1 cm per step, every step checked
    moves = c.sent("actor")
    assert 5 <= len(moves) <= 6 and all(
        np.linalg.norm(b[2][:3] - a[2][:3]) <= 0.01 + 1e-9 for a, b in zip(moves, moves[1:], strict=False)
    )
    arm = c.robot.arms["right"]
    home = arm.T_world_base @ kinematics.tcp(np.asarray(arm.config.home_q), arm.T_flange_tcp)
    np.testing.assert_allclose(arm.read().T_world_tcp[:3, 3], home[:3, 3], atol=1.5e-3)
    displaced(c, 0.35)
    with pytest.raises(SafetyError, match="jog it within 0.3 m"):
        c.robot.connect()
