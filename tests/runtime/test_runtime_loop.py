"""The stabilize-and-act state machine on a fake robot with fake models."""

from __future__ import annotations

import numpy as np
import pytest

from buds.errors import ConfigError
from buds.policy.base import Components
from buds.runtime import BimanualRobot, LoopConfig, LoopState, StabilizeActLoop, run_direct
from runtime.fakes import FakeArrival, FakePoint, FakePolicy, FakeRestab, FakeRobot, W, overhead

CENTRE = (W / 2, 24.0)  # deprojects to (0, 0.5, 0) on the table


def states(log) -> list[str]:
    """Event states with consecutive repeats collapsed."""
    out: list[str] = []
    for e in log.events:
        if not out or out[-1] != e.state:
            out.append(e.state)
    return out


def test_fake_robot_implements_protocol():
    assert isinstance(FakeRobot(), BimanualRobot)


def test_transitions_in_order_and_point_deprojected():
    robot, acting = FakeRobot(act_steps_to_done=5), FakePolicy()
    c = Components(acting=acting, keypoint=FakePoint(CENTRE), grasp=FakePoint((40.0, 30.0)), restab=FakeRestab())
    log = StabilizeActLoop(robot, c).run()
    assert states(log) == ["predict_keypoint", "stabilize", "pregrasp", "act", "done"]
    assert log.final_state == "done" and log.progress == 1.0
    np.testing.assert_allclose(robot.holds[0], [0.0, 0.5, 0.0], atol=1e-9)
    expected_grasp = overhead().deproject_pixel((40.0, 30.0), robot.depth)
    np.testing.assert_allclose(robot.grasps[0], expected_grasp)
    assert len(robot.actions) == 5
    assert acting.resets == 2  # segment start after the hold and after the pre-grasp


def test_restabilize_path_resets_policy_and_regrasps_after_release():
    robot = FakeRobot(act_steps_to_done=12, actor_grasped=True)
    robot.release_at = {6}
    acting = FakePolicy()
    keypoint = FakePoint(CENTRE, (W / 2 + 5, 24.0))
    c = Components(acting=acting, keypoint=keypoint, grasp=FakePoint((40.0, 30.0)), restab=FakeRestab(fire_on={3}))
    log = StabilizeActLoop(robot, c, LoopConfig(restab_consecutive=1)).run()
    assert log.final_state == "done"
    assert log.restabilizations == 1 and robot.releases == 1 and len(robot.holds) == 2
    assert robot.holds[1][0] == pytest.approx(5 / 50.0)  # the second keypoint, 5 px right at 1 m, f = 50 px
    seq = states(log)
    assert seq[:6] == ["predict_keypoint", "stabilize", "act", "restabilize", "stabilize", "act"]
    assert "pregrasp" in seq[6:]  # the actor let go at acting step 6 and grasped again
    assert robot.actor_releases == 1 and len(robot.grasps) == 1
    assert robot.views_cleared == ["stabilizer", "actor"]  # before f^k looks again, before f^g looks
    assert robot.asides == ["aside", "back"]  # the actor waits aside during the restabilize, then comes back
    fired = [e for e in log.events if e.restab]
    assert len(fired) == 1 and fired[0].state == "act"
    assert acting.resets == 3  # start, after the restabilize, after the re-grasp


def test_restab_needs_consecutive_positives_by_default():
    """A one-frame flicker of f^r is ignored; three positive steps in a row restabilize once."""
    robot = FakeRobot(act_steps_to_done=12, actor_grasped=True)
    restab = FakeRestab(fire_on={2, 5, 6, 7})
    c = Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE, (W / 2 + 5, 24.0)), restab=restab)
    log = StabilizeActLoop(robot, c).run()
    assert LoopConfig().restab_consecutive == 3
    fired = [e for e in log.events if e.restab]
    assert log.restabilizations == 1 and len(fired) == 1
    assert fired[0].restab_prob == 1.0 and restab.calls > 8
    assert len(robot.actions) == 12  # the flicker and the pending steps kept acting


def test_empty_handed_actor_waits_while_a_restab_is_pending():
    robot = FakeRobot(act_steps_to_done=4, actor_grasped=True)
    robot.release_at = {2}
    restab = FakeRestab(fire_on={3, 4, 5})  # f^r turns positive right after the actor lets go
    c = Components(
        acting=FakePolicy(), keypoint=FakePoint(CENTRE, (W / 2 + 5, 24.0)), grasp=FakePoint((40.0, 30.0)), restab=restab
    )
    log = StabilizeActLoop(robot, c).run()
    seq = states(log)
    assert seq.index("restabilize") < seq.index("pregrasp"), seq  # no pre-grasp under the old hold
    assert any(e.note == "restab pending" for e in log.events)


def test_no_valid_depth_is_refused_and_the_arm_does_not_move():
    robot = FakeRobot()
    robot.depth[20:28, 28:36] = 0.0  # a hole under the centre pixel
    c = Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE))
    log = StabilizeActLoop(robot, c, LoopConfig(max_keypoint_tries=3)).run()
    assert robot.holds == []
    assert log.final_state == "failed" and "refused" in log.reason
    refused = [e for e in log.events if e.note.startswith("refused")]
    assert len(refused) == 3 and all("no valid depth" in e.note for e in refused)
    assert robot.steps == 2  # waited a step between tries


def test_outside_workspace_is_refused_then_a_valid_keypoint_is_held():
    robot = FakeRobot(act_steps_to_done=2, actor_grasped=True)
    robot.depth[:] = 1.05  # 5 cm below the table: below the workspace floor
    robot.depth[:, W // 2 + 10 :] = 1.0
    c = Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE, (W / 2 + 12, 24.0)))
    log = StabilizeActLoop(robot, c).run()
    assert "outside the workspace" in log.events[0].note
    assert len(robot.holds) == 1 and robot.holds[0][2] == pytest.approx(0.0)
    assert log.final_state == "done"


def test_outside_the_image_is_refused():
    robot = FakeRobot()
    c = Components(acting=FakePolicy(), keypoint=FakePoint((-3.0, 10.0)))
    log = StabilizeActLoop(robot, c, LoopConfig(max_keypoint_tries=1)).run()
    assert robot.holds == [] and "outside the 64x48 image" in log.reason


def test_budget_exhaustion_fails_with_reason():
    robot = FakeRobot(budget=30, act_steps_to_done=10_000, actor_grasped=True)
    log = StabilizeActLoop(robot, Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE))).run()
    assert log.final_state == "failed" and "budget of 30" in log.reason
    assert robot.steps == 30 and log.steps == 30


def test_latency_recorded_on_act_steps():
    robot = FakeRobot(act_steps_to_done=6, actor_grasped=True)
    c = Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE), restab=FakeRestab(fire_on={1, 2, 3}))
    log = StabilizeActLoop(robot, c).run()
    acts = [e for e in log.events if e.state == "act"]
    assert acts and all(e.latency_ms is not None and e.latency_ms >= 0 for e in acts)
    assert all(e.restab is not None for e in acts)
    restab_kp = [e for e in log.events if e.state == "restabilize"]
    assert restab_kp and restab_kp[0].latency_ms is not None  # f^k when restabilizing counts
    assert len(log.latencies_ms()) == len(acts) + len(restab_kp)


def test_failed_holds_give_up():
    robot = FakeRobot(actor_grasped=True)
    robot.hold_succeeds = False
    log = StabilizeActLoop(robot, Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE))).run()
    assert log.final_state == "failed" and "hold failed 2 times" in log.reason
    # Between the two tries the empty stabilizer leaves the keypoint camera's view (once, before f^k looks again).
    assert robot.views_cleared == ["stabilizer"] and len(robot.holds) == 2


def test_missing_grasp_model_fails_cleanly():
    robot = FakeRobot(actor_grasped=False)
    log = StabilizeActLoop(robot, Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE))).run()
    assert log.final_state == "failed" and "no grasp model" in log.reason


def test_stabilizer_policy_drives_until_arrival_then_holds_there():
    robot = FakeRobot(act_steps_to_done=3, actor_grasped=True)
    stab = FakePolicy(action=(0.01, 0.0, -0.02))
    c = Components(acting=FakePolicy(), stabilizer_policy=stab, arrival=FakeArrival(after=4))
    log = StabilizeActLoop(robot, c).run()
    assert len(robot.stabilizer_moves) == 4 and stab.resets == 1
    np.testing.assert_allclose(robot.holds[0], [0.04, 0.5, 0.22])
    assert log.final_state == "done"


def test_components_need_a_way_to_stabilize():
    with pytest.raises(ConfigError):
        StabilizeActLoop(FakeRobot(), Components(acting=FakePolicy()))


def test_direct_policy_runs_to_budget():
    robot = FakeRobot(budget=7, act_steps_to_done=100)
    log = run_direct(robot, FakePolicy(action=np.zeros(14)))
    assert log.final_state == "failed" and len(log.events) == 7
    assert all(e.state == LoopState.ACT.value and e.latency_ms is not None for e in log.events)


def test_a_robot_that_never_moves_cannot_spin_the_loop():
    class StuckRelease(FakeRobot):
        def actor_release_needed(self):
            return True  # and release_actor takes no step

        def release_actor(self):
            from buds.runtime.interface import MotionResult

            return MotionResult(True, 0)

    robot = StuckRelease(budget=40, actor_grasped=True)
    log = StabilizeActLoop(robot, Components(acting=FakePolicy(), keypoint=FakePoint(CENTRE))).run()
    assert log.final_state == "failed" and "budget" in log.reason


def test_without_a_stabilizer_it_parks_and_the_actor_acts_alone():
    robot, acting, restab = FakeRobot(act_steps_to_done=4, actor_grasped=True), FakePolicy(), FakeRestab(fire_on={1})
    log = StabilizeActLoop(robot, Components(acting=acting, restab=restab), LoopConfig(stabilize=False)).run()
    assert log.final_state == "done" and robot.parked == ["stabilizer"]
    assert robot.holds == [] and log.restabilizations == 0  # f^r is not asked: there is no hold to move
    assert len(robot.actions) == 4 and acting.resets == 1
    with pytest.raises(ConfigError, match="keypoint model"):
        StabilizeActLoop(robot, Components(acting=acting))  # with a stabilizer, it needs a point to hold


def test_the_monitors_answer_the_task_questions():
    from buds.real.operator import OperatorMonitor, ScriptedOperator
    from buds.runtime.monitor import OracleMonitor, TaskMonitor
    from buds.sim.env import BudsEnv

    steps = [0]
    operator = OperatorMonitor(ScriptedOperator(lambda: steps[0], done_after_steps=3, release_at=(2,)), lambda: True)
    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=0)
    oracle = OracleMonitor(env)
    for monitor in (operator, oracle):
        assert isinstance(monitor, TaskMonitor)
    assert not operator.is_done() and not operator.actor_release_needed()
    steps[0] = 2
    assert operator.actor_release_needed() and not operator.actor_release_needed()  # a request is consumed
    steps[0] = 3
    assert operator.is_done() and operator.progress() is None and operator.annotations() == {}
    assert oracle.actor_grasped() is False and oracle.progress() == 0.0 and not oracle.is_done()
    assert oracle.annotations()["subtask"] == 0 and oracle.annotations()["progress"] == 0.0
    env.close()


def test_a_scripted_episode_that_raises_stops_instead_of_passing_as_a_bad_episode(monkeypatch):
    from buds.runtime.scripted import ScriptedEpisodeError, run_scripted_episode
    from buds.sim.env import BudsEnv

    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=0)
    expert = env.task.make_actor_expert(np.random.default_rng(0))

    def broken(env):
        raise ZeroDivisionError("a bug in the expert")

    monkeypatch.setattr(expert, "action", broken)
    with pytest.raises(ScriptedEpisodeError, match="a bug in the expert"):
        run_scripted_episode(env, "oracle", expert, max_steps=80)
    env.close()


def test_a_scripted_episode_with_a_learned_actor_lets_it_act_and_resets_it_after_each_restabilize():
    """``run_scripted_episode(acting=...)``: the given policy acts instead of the scripted expert (restab rollouts
    of a learned π^a), and it starts afresh after every restabilize, as in BUDS."""
    from buds.policy.oracle import ExpertActing
    from buds.runtime.scripted import run_scripted_episode
    from buds.sim.env import BudsEnv

    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=0)
    inner = ExpertActing(env, env.task.make_actor_expert(np.random.default_rng(0)))
    calls = {"act": 0, "reset": 0}

    class Counting:
        def reset(self):
            calls["reset"] += 1
            inner.reset()

        def act(self, obs):
            calls["act"] += 1
            return inner.act(obs)

    unused = env.task.make_actor_expert(np.random.default_rng(1))
    unused.action = lambda scene: pytest.fail("the scripted expert acted although a policy was given")
    result = run_scripted_episode(env, "oracle", unused, acting=Counting())
    env.close()
    assert result.progress >= 0.95 and result.restabilizations == 2
    assert calls["act"] > 100
    assert calls["reset"] >= 3  # each of the three segments (two restabilizes) starts with a reset
