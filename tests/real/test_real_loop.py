"""Algorithm 1 on the fake UR cell: the runtime's loop drives the real backend, and every safety rule holds."""

from __future__ import annotations

import numpy as np
import pytest

from buds.errors import ConfigError
from buds.real.config import RealConfig
from buds.real.fake_rtde import SAFETY_PROTECTIVE
from buds.real.pose import pose_to_matrix
from buds.real.session import run_episode
from buds.runtime.loop import LoopConfig, StabilizeActLoop

from .cell import STAB_POINT, Cell, Scripted, components, pixel_of

DOWN = (0.0, 0.0, -0.002)


def test_loop_drives_the_real_backend_through_an_episode(cell):
    cell.robot.budget = 120
    result = run_episode(cell.robot, components(Scripted([DOWN])))
    states = {e.state for e in result.log.events}
    assert {"predict_keypoint", "stabilize", "act"} <= states
    assert result.ok and result.log.reason == "step budget of 120 exhausted"
    # the stabilizer went to the keypoint and closed; the actor moved down 5 mm per acting step
    stab_tcp = pose_to_matrix(cell.arm("stabilizer").tcp_pose())
    world = cell.robot.arms[cell.config.stabilizer_arm].T_world_base @ stab_tcp
    np.testing.assert_allclose(world[:3, 3], STAB_POINT, atol=1.5e-3)
    assert cell.arm("stabilizer").gripper_pos == 255
    acts = sum(1 for e in result.log.events if e.state == "act")
    assert acts > 10 and len(cell.sent("actor")) >= acts
    # both arms were stopped at the end, as every run ends
    for role in ("stabilizer", "actor"):
        assert cell.sent(role, "servoStop") and cell.sent(role, "stopScript")


def test_watchdog_is_set_right_after_connecting(cell):
    for role in ("stabilizer", "actor"):
        assert cell.arm(role).calls[0] == "setWatchdog"
        assert cell.arm(role).watchdog_period_s == pytest.approx(1.0 / cell.config.limits.watchdog_min_hz)


@pytest.mark.parametrize("bad", [(np.nan, 0.0, 0.0), (0.0, np.inf, 0.0), (0.05, 0.0, 0.0), (0.0, 0.0, -0.0101)])
def test_nan_or_oversized_action_is_refused_and_the_arm_does_not_move(cell, bad):
    policy = Scripted([DOWN, DOWN, DOWN, bad])
    before = {}

    def remember(i):
        if i == 3:
            before["pose"] = cell.arm("actor").tcp_pose()
            before["sent"] = len(cell.sent("actor"))

    policy.hook = remember
    result = run_episode(cell.robot, components(policy))
    assert not result.ok and "refused" in result.safety_stop
    # the loop's own guard refuses a non-finite action; the backend's tighter per-step limit refuses the rest
    assert (
        ("non-finite" in result.safety_stop)
        if not np.all(np.isfinite(bad))
        else ("right arm action" in result.safety_stop)
    )
    assert len(cell.sent("actor")) == before["sent"]  # nothing sent after the bad action
    np.testing.assert_array_equal(cell.arm("actor").tcp_pose(), before["pose"])
    assert result.log.final_state == "failed"


@pytest.mark.parametrize("case", ["no_depth", "outside_workspace"])
def test_bad_stabilizing_keypoint_is_refused_and_the_stabilizer_does_not_move(tmp_path, case):
    from .cell import TABLE_DEPTH_M, H, W, write_frames

    depth = np.full((H, W), TABLE_DEPTH_M, np.float32)
    if case == "no_depth":
        px = pixel_of(STAB_POINT)
        depth[int(px[1]) - 2 : int(px[1]) + 3, int(px[0]) - 2 : int(px[0]) + 3] = 0.0
        comps = components(Scripted([DOWN]))
    else:
        comps = components(Scripted([DOWN]), point=np.array([-0.6, 0.5, 0.05]))  # x beyond the box
    write_frames(tmp_path / "frames", depth=depth)
    c = Cell(tmp_path)
    pose0 = c.arm("stabilizer").tcp_pose()
    result = run_episode(c.robot, comps, LoopConfig(max_keypoint_tries=3))
    assert result.log.final_state == "failed" and "3 stabilizing keypoints refused" in result.log.reason
    assert ("no valid depth" if case == "no_depth" else "outside the workspace") in result.log.reason
    assert c.sent("stabilizer") == [] and c.sent("stabilizer", "gripper") == []
    np.testing.assert_array_equal(c.arm("stabilizer").tcp_pose(), pose0)


def test_hold_outside_the_stabilizers_box_is_refused_by_the_backend_too(cell):
    result = cell.robot.hold(np.array([0.4, 0.5, 0.05]))  # inside the right arm's box, not the left's
    assert not result.success and "outside the workspace box" in result.reason
    assert cell.sent("stabilizer") == []


def test_stalled_loop_trips_the_watchdog_and_both_arms_stop(cell):
    period = 1.0 / cell.config.limits.watchdog_min_hz

    def stall(i):
        if i == 5:
            cell.clock.advance(1.0)  # the policy hangs for a second: nobody kicks the watchdog

    result = run_episode(cell.robot, components(Scripted([DOWN], hook=stall)))
    assert "watchdog" in result.safety_stop and "stalled" in result.safety_stop
    for role in ("stabilizer", "actor"):
        arm = cell.arm(role)
        assert arm.watchdog_tripped_at is not None and not arm.script_running
        last_servo = max(t for t, m, _ in arm.sent if m == "servoL") if cell.sent(role) else -np.inf
        assert last_servo <= arm.watchdog_tripped_at  # nothing moved after the controller stopped it
        assert arm.watchdog_tripped_at - arm.last_kick_s == pytest.approx(period)
        assert cell.sent(role, "servoStop") and cell.sent(role, "stopScript")


def test_exception_inside_a_policy_stops_both_arms(cell):
    def boom(i):
        if i == 4:
            raise RuntimeError("policy crashed")

    try:
        result = run_episode(cell.robot, components(Scripted([DOWN], hook=boom)))
        assert result.log.final_state == "failed" and "policy crashed" in result.log.reason
    except RuntimeError as exc:  # a loop that lets exceptions through: run_episode re-raises after the stop
        assert "policy crashed" in str(exc)
    for role in ("stabilizer", "actor"):
        methods = [m for _, m, _ in cell.arm(role).sent]
        assert methods[-2:] == ["servoStop", "stopScript"]


def test_camera_that_stops_delivering_makes_the_arms_hold_then_stop_within_the_bound(tmp_path):
    c = Cell(tmp_path, loop_frames=False, n_frames=60)  # 6 s of frames, then the camera goes silent
    L = c.config.limits
    result = run_episode(c.robot, components(Scripted([DOWN])))
    assert "camera 'overhead' stale" in result.safety_stop and "both arms stopped" in result.safety_stop
    last_frame_s = c.camera._t0 + 59 / c.camera.fps
    stopped_at = next(t for t, m, _ in c.arm("actor").sent if m == "servoStop")
    # the stated bound: frame age limit + hold limit + one control period
    assert stopped_at - last_frame_s <= L.max_frame_age_s + L.max_hold_s + L.control_period_s + 1e-9
    for role in ("stabilizer", "actor"):
        moves = [t for t, m, _ in c.arm(role).sent if m == "servoL"]
        assert not moves or max(moves) <= last_frame_s + L.max_frame_age_s + 1e-9  # held still once stale
    assert result.held_steps == pytest.approx(L.max_hold_s / L.control_period_s, abs=2)


class Dropout:
    """A recorded camera that delivers nothing new between ``t_off`` and ``t_on`` (s after start)."""

    def __init__(self, inner, t_off: float, t_on: float):
        self.inner, self.name, self.t_off, self.t_on, self.frozen = inner, inner.name, t_off, t_on, None

    def start(self):
        self.inner.start()

    def intrinsics(self):
        return self.inner.intrinsics()

    def stop(self):
        self.inner.stop()

    def latest(self):
        t = self.inner.clock.now() - self.inner._t0
        if self.t_off <= t < self.t_on:
            if self.frozen is None:
                self.frozen = self.inner.latest()
            return self.frozen
        return self.inner.latest()


def test_camera_dropout_shorter_than_the_bound_holds_then_recovers(tmp_path):
    c = Cell(tmp_path, wrap_camera=lambda inner: Dropout(inner, 5.0, 5.6))
    cam = c.camera
    c.robot.budget = 110
    result = run_episode(c.robot, components(Scripted([DOWN])))
    assert result.ok and result.log.reason == "step budget of 110 exhausted"
    L = c.config.limits
    assert 3 <= result.held_steps <= int((0.6 - L.max_frame_age_s) / L.control_period_s) + 2
    t0 = cam.inner._t0
    moves = [t - t0 for t, m, _ in c.arm("actor").sent if m == "servoL"]
    assert not [t for t in moves if 5.0 + L.max_frame_age_s + 1e-9 < t < 5.6]  # held during the dropout
    assert any(t > 5.7 for t in moves)  # and acted again after it


def test_reconnect_sends_no_command_computed_before_the_outage(cell):
    ip = cell.ip("actor")
    L = cell.config.limits
    marks = {}

    def outage(i):
        if i == 6:
            marks["last_before"] = cell.sent("actor")[-1][2].copy()
            cell.fake.drop_connection(ip)
            # while it was away, the arm was jogged 4 cm along x on the pendant
            state = cell.fake.arms[ip]
            from buds.real import kinematics
            from buds.real.pose import matrix_to_pose

            T = pose_to_matrix(state.tcp_pose())
            T[0, 3] += 0.04
            state.q = kinematics.inverse(T, state.q, state.T_flange_tcp)
            marks["jogged"] = matrix_to_pose(T)

    cell.robot.budget = 150
    result = run_episode(cell.robot, components(Scripted([DOWN], hook=outage)))
    assert result.ok and result.reconnects == 1
    calls = cell.arm("actor").calls
    i = calls.index("reconnect")
    assert calls[i + 2] == "setWatchdog"  # control, receive, then the watchdog again
    sent = [p for _, m, p in cell.arm("actor").sent if m == "servoL"]
    first_after = next(k for k, p in enumerate(sent) if np.allclose(p, marks["last_before"]))
    new = sent[first_after + 1]
    # the first target after the reconnect starts from where the arm is now, not from the old plan
    assert np.linalg.norm(new[:3] - marks["jogged"][:3]) <= L.max_step_m + 1e-9
    assert np.linalg.norm(new[:3] - marks["last_before"][:3]) > 0.03


def test_a_target_computed_before_a_reconnect_is_dropped(cell):
    arm = cell.robot.arms[cell.config.actor_arm]
    reading = arm.read()
    T = reading.T_world_tcp.copy()
    T[2, 3] -= 0.005
    generation = arm.generation
    cell.fake.drop_connection(cell.ip("actor"))
    arm.reconnect()
    arm.servo(T, generation)
    assert cell.sent("actor") == []
    arm.servo(T, arm.generation)
    assert len(cell.sent("actor")) == 1


def test_protective_stop_ends_the_run_with_a_clear_message_and_is_never_unlocked(cell):
    def stop(i):
        if i == 3:
            cell.fake.protective_stop(cell.ip("actor"))

    result = run_episode(cell.robot, components(Scripted([DOWN], hook=stop)))
    assert "right arm is in protective stop" in result.safety_stop
    assert "teach pendant" in result.safety_stop and "never unlocks" in result.safety_stop
    assert result.log.final_state == "failed" and "protective stop" in result.log.reason
    assert cell.arm("actor").safety_mode == SAFETY_PROTECTIVE  # still stopped: nothing unlocked it
    for role in ("stabilizer", "actor"):
        assert cell.sent(role, "servoStop") and cell.sent(role, "stopScript")
        assert not [c for c in cell.arm(role).calls if "unlock" in c.lower()]


def test_stale_robot_state_holds_then_stops(cell):
    def freeze(i):
        if i == 2:
            cell.fake.freeze_state(cell.ip("stabilizer"))

    result = run_episode(cell.robot, components(Scripted([DOWN], hook=freeze)))
    assert "left arm state stale" in result.safety_stop
    assert result.held_steps >= 9


def test_the_loop_is_the_runtimes(cell):
    loop = StabilizeActLoop(cell.robot, components(Scripted([DOWN])))
    assert type(loop).__module__ == "buds.runtime.loop"


def test_actor_pregrasps_with_f_g_then_acts(tmp_path):
    from buds.real.config import RealConfig

    from .cell import Point

    c = Cell(tmp_path, config=RealConfig(actor_holds_tool=False, budget_steps=150))
    comps = components(Scripted([(0.0, 0.0, 0.002)]))  # lift what it grasped
    grasp = np.array([0.12, 0.5, 0.05])
    comps.grasp = Point(pixel_of(grasp))
    result = run_episode(c.robot, comps)
    states = [e.state for e in result.log.events]
    assert result.ok and "pregrasp" in states and states.count("act") > 10, (result.safety_stop, states)
    grasp_event = next(e for e in result.log.events if e.state == "pregrasp")
    assert grasp_event.success and np.allclose(grasp_event.point_world, grasp, atol=1e-6)
    assert c.arm("actor").gripper_pos == 255  # closed on the tool, then every acting step lifted it 2 mm
    actor = c.robot.arms[c.config.actor_arm].read().T_world_tcp[:3, 3]
    acted = sum(1 for e in result.log.events if e.state == "act" and e.latency_ms is not None and not e.note)
    np.testing.assert_allclose(actor, grasp + [0, 0, 0.002 * acted], atol=0.0025)


def _actor_tcp(cell) -> np.ndarray:
    arm = cell.robot.arms[cell.config.actor_arm]
    return (arm.T_world_base @ pose_to_matrix(cell.arm("actor").tcp_pose()))[:3, 3]


def test_actor_steps_aside_in_checked_steps_and_comes_back(tmp_path):
    """``actor_aside`` (Cut Vegetable's knife out of the overhead view while the stabilizer restabilizes): the
    actor goes there in bounded servo steps and back to the pose it left; without one in the config, nothing moves."""
    home = Cell(tmp_path).robot._readings["right"].T_world_tcp[:3, 3].copy()
    aside = home + np.array([0.05, -0.03, 0.04])
    cell = Cell(tmp_path, RealConfig(actor_holds_tool=True, budget_steps=200, actor_aside=tuple(aside)))
    start = _actor_tcp(cell)
    sent = len(cell.sent("actor"))
    result = cell.robot.actor_aside()
    assert result.success and result.steps > 0, result
    np.testing.assert_allclose(_actor_tcp(cell), aside, atol=2e-3)
    moves = np.array([s[2][:3] for s in cell.sent("actor")[sent:]])  # base frame: the same distances
    assert (
        len(moves) >= 2 and np.linalg.norm(np.diff(moves, axis=0), axis=1).max() <= cell.config.limits.max_step_m + 1e-9
    )
    assert cell.robot.actor_aside().steps == 0  # already aside
    assert cell.robot.actor_back().success
    np.testing.assert_allclose(_actor_tcp(cell), start, atol=2e-3)
    plain = Cell(tmp_path)
    before = len(plain.sent("actor"))
    assert "no actor_aside" in plain.robot.actor_aside().reason and len(plain.sent("actor")) == before


def test_actor_aside_must_be_a_finite_point():
    with pytest.raises(ConfigError, match="actor_aside"):
        RealConfig(actor_aside=(0.1, float("nan"), 0.3))
    with pytest.raises(ConfigError, match="actor_aside"):
        RealConfig(actor_aside=(0.1, 0.2))
