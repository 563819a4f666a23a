"""The ``oracle`` method end to end through the simulator adapter, and against the scripted oracle runner."""

from __future__ import annotations

import numpy as np
import pytest

from buds.evaluation import EvalConfig, load_method, run, run_trial
from buds.policy.base import KeypointPrediction
from buds.runtime.loop import KeypointRefused, resolve_point
from buds.runtime.scripted import run_scripted_episode
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv
from buds.sim.task import make_task, task_names


@pytest.mark.parametrize("method", ["oracle", "oracle-pixels"])
def test_oracle_on_probe_task_restabilizes_and_succeeds(tmp_path, method):
    result = run(
        EvalConfig(task="probe_box", method=method, trials=1, width=64, height=48, video=str(tmp_path / "v.mp4"))
    )
    trial = result["trials"][0]
    assert trial["seed"] == 100_000
    assert trial["progress"] == pytest.approx(1.0) and trial["failure"] is None
    assert trial["restabilizations"] == 1
    assert result["mean"] == pytest.approx(1.0) and result["std"] == 0.0
    assert result["latency_ms"]["median"] is not None
    assert (tmp_path / "v.mp4").stat().st_size > 0


def test_the_keypoint_camera_renders_only_when_read_and_the_episode_is_the_same():
    """oracle-pixels deprojects the keypoint camera's depth: rendered every step or only when f^k looks, the
    episode is the same, step for step."""
    logs = []
    for cameras in (("overhead",), ()):
        env = BudsEnv("probe_box", cameras=cameras, width=64, height=48)
        trial = run_trial(env, load_method("oracle-pixels", None, env.task), seed=4)
        env.close()
        logs.append([(e.step, e.state, e.point_world, e.success) for e in trial.log.events])
        assert trial.progress == pytest.approx(1.0) and trial.restabilizations == 1
    assert logs[0] == logs[1]

    env = BudsEnv("probe_box", cameras=(), width=64, height=48)
    obs, _ = env.reset(seed=4)
    robot = SimRobot(env, obs)
    renders = []
    render = env.render_camera
    env.render_camera = lambda name, depth=True: renders.append(name) or render(name, depth)
    seen = robot.observe()
    assert {"overhead_rgb", "overhead_depth"} <= set(seen) and "overhead_rgb" not in obs
    assert renders == []  # nothing rendered until read
    rgb, depth = seen["overhead_rgb"], seen["overhead_depth"]
    assert renders == ["overhead"]  # once for both
    want_rgb, want_depth = render("overhead", True)
    np.testing.assert_array_equal(rgb, want_rgb)
    np.testing.assert_array_equal(depth, want_depth)
    with pytest.raises(KeyError):
        seen["side_rgb"]  # a camera neither observed nor on demand
    env.close()


def test_sim_adapter_annotations_and_refusal_off_the_table():
    env = BudsEnv("probe_box", cameras=("overhead",), width=64, height=48)
    obs, _ = env.reset(seed=3)
    robot = SimRobot(env, obs, budget=20)
    ann = robot.annotations()
    assert set(ann) >= {"restabilize_needed", "stabilizer_in_region", "progress"}
    assert robot.budget == 20 and robot.actor_grasped() and not robot.actor_release_needed()
    box_px = env.task.oracle(env).stabilize_point_px
    point = resolve_point(robot, KeypointPrediction(box_px, "overhead"), obs)
    assert np.linalg.norm(point[:2] - env.task.oracle(env).stabilize_point_world[:2]) < 0.01
    with pytest.raises(KeypointRefused, match="outside the workspace"):
        resolve_point(robot, KeypointPrediction(np.array([0.5, 0.5]), "overhead"), obs)  # the floor
    env.close()


# Jacket Zip (cloth) takes ~1 min an episode here: checked by hand (seed 0: 1.0 in 383 steps, 6 restabilizations, as scripted).
REAL_TASKS = [t for t in ("marker_cap", "pepper_grinder", "cut_vegetable") if t in task_names()]


@pytest.mark.slow
@pytest.mark.parametrize("task", REAL_TASKS)
def test_oracle_method_matches_scripted_oracle(task):
    env = BudsEnv(task, cameras=(make_task(task).keypoint_camera,), width=80, height=60)
    env.reset(seed=0)
    scripted = run_scripted_episode(env, "oracle", env.task.make_actor_expert(np.random.default_rng(0)))
    method = load_method("oracle", None, env.task)
    trial = run_trial(env, method, seed=0)
    env.close()
    assert trial.progress == pytest.approx(scripted.progress, abs=0.1)
    assert trial.restabilizations == scripted.restabilizations


def test_deprojected_oracle_pixels_hold_the_box():
    from buds.policy.base import Components
    from buds.policy.oracle import ExpertActing, OracleRestab, OracleStabilizePoint
    from buds.runtime.loop import StabilizeActLoop

    env = BudsEnv("probe_box", cameras=("overhead",), width=64, height=48)
    obs, _ = env.reset(seed=5)
    robot = SimRobot(env, obs)
    expert = env.task.make_actor_expert(np.random.default_rng(5))
    c = Components(ExpertActing(env, expert), OracleStabilizePoint(env, pixels_only=True), restab=OracleRestab(env))
    log = StabilizeActLoop(robot, c).run()  # clear_view: the stabilizer's own gripper would hide the box
    env.close()
    holds = [e for e in log.events if e.state == "stabilize"]
    assert holds[0].point_world[2] == pytest.approx(0.06, abs=0.005)  # the box's top face, seen by the depth camera
    assert log.final_state == "done" and log.restabilizations == 1


def test_top_down_grasp_points_are_raised_clear_of_the_table():
    from buds.sim.task import make_task
    from buds.taskspec import MIN_TOPDOWN_GRASP_Z_M

    task = make_task("workcell")
    low = np.array([0.0, 0.5, 0.004])
    assert task.grasp_point_from_surface(low, "stabilizer")[2] == MIN_TOPDOWN_GRASP_Z_M
    assert task.grasp_point_from_surface(np.array([0.0, 0.5, 0.05]), "actor")[2] == 0.05
    task.stabilizer_grasp_rot = lambda: np.eye(3)  # a side grasp is left alone
    assert task.grasp_point_from_surface(low, "stabilizer")[2] == 0.004
