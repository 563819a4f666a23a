"""The loop checks every command before the robot gets it, and a bad policy, model or robot ends only its own
trial, as a recorded failure with its cause; the evaluation goes on."""

from __future__ import annotations

import numpy as np
import pytest

from buds.errors import SafetyError
from buds.evaluation.failures import attribute_failure
from buds.policy.base import Components, KeypointPrediction
from buds.runtime import LoopConfig, StabilizeActLoop, run_direct
from buds.runtime.loop import EndCause, KeypointRefused, resolve_point
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv
from runtime.fakes import FakeArrival, FakePoint, FakePolicy, FakeRobot, W

CENTRE = (W / 2, 24.0)


def _loop(robot, acting, **kw):
    return StabilizeActLoop(robot, Components(acting=acting, keypoint=FakePoint(CENTRE), **kw)).run()


@pytest.mark.parametrize(
    "action, words",
    [((np.nan, 0.0, 0.0), "non-finite"), ((5.0, 0.0, 0.0), "per-step bound"), ((0.0, 0.0, 0.0, 0.0), "shape")],
    ids=["nan", "huge", "shape"],
)
def test_bad_actor_commands_never_reach_the_robot(action, words):
    robot = FakeRobot(actor_grasped=True)
    log = _loop(robot, FakePolicy(action))
    assert robot.actions == [], "nothing was sent"
    assert log.final_state == "failed" and log.end_cause == EndCause.COMMAND_REFUSED.value
    assert words in log.reason
    assert [e.state for e in log.events if e.refused] == ["act"]
    assert attribute_failure(log) == "acting"


def test_bad_stabilizer_step_is_refused():
    robot = FakeRobot(actor_grasped=True)
    c = Components(acting=FakePolicy(), stabilizer_policy=FakePolicy((0.0, np.inf, 0.0)), arrival=FakeArrival(5))
    log = StabilizeActLoop(robot, c, LoopConfig()).run()
    assert robot.stabilizer_moves == [] and log.end_cause == EndCause.COMMAND_REFUSED.value
    assert attribute_failure(log) == "stabilize_point"


class Broken:
    def reset(self):
        pass

    def act(self, obs):
        raise RuntimeError("policy exploded")

    def predict(self, obs):
        raise RuntimeError("keypoint model exploded")


def test_an_exception_in_a_policy_or_model_ends_the_trial_with_its_reason():
    log = _loop(FakeRobot(actor_grasped=True), Broken())
    assert log.end_cause == EndCause.EXCEPTION.value and log.reason == "RuntimeError: policy exploded"
    assert attribute_failure(log) == "error"
    log = StabilizeActLoop(FakeRobot(), Components(acting=FakePolicy(), keypoint=Broken())).run()
    assert log.end_cause == EndCause.EXCEPTION.value and "keypoint model exploded" in log.reason


def test_monolithic_nan_action_is_refused():
    robot = FakeRobot()
    log = run_direct(robot, FakePolicy(np.full(14, np.nan)))
    assert robot.actions == [] and log.end_cause == EndCause.COMMAND_REFUSED.value and log.events[-1].refused
    log = run_direct(FakeRobot(), Broken())
    assert log.end_cause == EndCause.EXCEPTION.value


def test_hold_point_is_rechecked_after_the_sim_robots_correction(monkeypatch):
    """The robot turns a seen surface point into its grasp point (seen-point and grasp-height corrections); the
    workspace check is on the corrected point, and the robot checks what it is told to hold once more."""
    env = BudsEnv("marker_cap", width=32, height=24)
    try:
        obs, _ = env.reset(seed=0)
        robot = SimRobot(env, obs)
        px = env.task.oracle(env).stabilize_point_px
        pred = KeypointPrediction(np.asarray(px, float), env.task.keypoint_camera)
        assert np.all(np.isfinite(resolve_point(robot, pred, robot.observe())))  # a point on the table passes
        # A correction that moves the point out of the workspace.
        monkeypatch.setattr(env.task, "grasp_point_from_surface", lambda p, role: np.asarray(p) + [0.0, 0.0, 5.0])
        with pytest.raises(KeypointRefused, match="outside the workspace"):
            resolve_point(robot, pred, robot.observe())
        with pytest.raises(SafetyError, match="outside the workspace"):
            robot.hold(robot.grasp_point(np.asarray(env.task.oracle(env).stabilize_point_world), "stabilizer"))
        assert env.steps == 0, "no arm moved"
    finally:
        env.close()
