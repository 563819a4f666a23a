"""Pepper Grinder: the stabilizer must carry the grinder over each plate in order; grinding follows the hinge."""

import numpy as np
import pytest

import buds  # noqa: F401  (registers the environments)
from buds.runtime.roles import Roles
from buds.runtime.scripted import run_scripted_episode
from buds.runtime.sim_robot import SimRobot
from buds.sim.arms import SimArms
from buds.sim.env import BudsEnv
from buds.sim.oracle import Oracle
from buds.sim.tasks.pepper_grinder import GRINDERS, PepperGrinder

MAX_STEP_DISPLACEMENT_M = 0.08  # per control step: the arm's 0.05 m limit plus margin; a teleport is far more


def _env(variant: str = "train") -> BudsEnv:
    return BudsEnv("pepper_grinder", variant=variant, cameras=(), depth=False)


def _episode(condition: str, seed: int, variant: str = "train", observers=None):
    env = _env(variant)
    try:
        env.reset(seed=seed)
        expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919))
        return run_scripted_episode(env, condition, expert, observers=observers)
    finally:
        env.close()


@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_grinds_all_three_plates(seed):
    result = _episode("oracle", seed)
    assert result.progress >= 0.95, result
    assert result.restabilizations == 2


@pytest.mark.parametrize("condition", ["none", "poor"])
@pytest.mark.parametrize("seed", [0, 1])
def test_without_a_good_hold_nothing_counts(condition, seed):
    assert _episode(condition, seed).progress <= 0.30


def test_without_restabilizing_only_the_first_plate_counts():
    assert _episode("no_restab", 2).progress == pytest.approx(1 / 3)


def test_a_grasp_at_the_seen_knob_top_closes_around_the_knob_middle():
    """f^g's pixel deprojects onto the knob's cap (what the overhead camera sees); the grasp goes to the middle of
    the knob, where the oracle grasps, not 3 cm above it; the oracle's own point passes through unchanged."""
    env = BudsEnv("pepper_grinder", cameras=())
    env.reset(seed=0)
    robot, checked = SimRobot(env, {}), []

    def at_pregrasp(phase):  # the grinder is carried over a plate: what f^g would see now
        if phase != "actor_grasp":
            return
        oracle = env.task.oracle(env)
        rgb, depth = env.render_camera("overhead")
        surface = env.camera("overhead").deproject_pixel(oracle.actor_grasp_px, depth)
        assert surface[2] - oracle.actor_grasp_world[2] > 0.02  # the camera sees the top
        grasp = env.task.grasp_point_from_surface(surface, "actor")
        assert abs(grasp[2] - oracle.actor_grasp_world[2]) < 0.004
        assert np.linalg.norm(grasp[:2] - oracle.actor_grasp_world[:2]) < 0.01  # about one overhead pixel
        again = env.task.grasp_point_from_surface(oracle.actor_grasp_world, "actor")
        assert np.linalg.norm(again - oracle.actor_grasp_world) < 0.004
        checked.append(phase)

    robot.roles.phase_listeners.append(at_pregrasp)
    run_scripted_episode(env, "oracle", env.task.make_actor_expert(np.random.default_rng(0)), robot=robot)
    env.close()
    assert len(checked) == 3  # one pre-grasp per plate


def test_a_free_grinder_turns_with_its_top():
    """Nothing holds the body (condition ``none``): the actor's twist turns mostly the whole grinder.

    Some of the twist still slips through the hinge (≈ 0.35 of the body's turn here): the actor's grasp presses
    the free grinder onto the table, whose friction then resists the body. The held grinder (next test) turns
    its top by the full twist.
    """
    env = _env()
    env.reset(seed=3)
    task: PepperGrinder = env.task
    roles = Roles(SimArms(env))
    roles.park(roles.stabilizer)
    assert roles.actor_grasp(task.oracle(env).actor_grasp_world).success
    expert = task.make_actor_expert(np.random.default_rng(0))
    expert.reset(env)
    body_turn = hinge_turn = 0.0
    prev_body = np.arctan2(env.data.xmat[task._body][3], env.data.xmat[task._body][0])
    prev_hinge = float(env.data.qpos[task._twist_q])
    for _ in range(8):  # one stroke of the twist
        roles.act(expert.action(env))
        body = np.arctan2(env.data.xmat[task._body][3], env.data.xmat[task._body][0])
        body_turn += abs(np.angle(np.exp(1j * (body - prev_body))))
        hinge_turn += abs(float(env.data.qpos[task._twist_q]) - prev_hinge)
        prev_body, prev_hinge = body, float(env.data.qpos[task._twist_q])
    env.close()
    assert body_turn > 1.5, body_turn
    assert hinge_turn < 0.5 * body_turn, (hinge_turn, body_turn)


def test_held_grinder_stays_put_while_the_top_turns():
    env = _env()
    env.reset(seed=5)
    task: PepperGrinder = env.task
    roles = Roles(SimArms(env))
    assert roles.hold(task.oracle(env).stabilize_point_world).success
    assert roles.actor_grasp(task.oracle(env).actor_grasp_world).success
    expert = task.make_actor_expert(np.random.default_rng(0))
    expert.reset(env)
    start = env.data.xpos[task._body].copy()
    prev, turned = float(env.data.qpos[task._twist_q]), 0.0
    for _ in range(8):
        roles.act(expert.action(env))
        turned += abs(float(env.data.qpos[task._twist_q]) - prev)
        prev = float(env.data.qpos[task._twist_q])
    moved = np.linalg.norm(env.data.xpos[task._body] - start)
    env.close()
    assert moved < 0.002, moved
    assert turned > 1.5, turned


def test_oracle_keys_and_region():
    env = _env()
    env.reset(seed=0)
    oracle = env.task.oracle(env)
    assert isinstance(oracle, Oracle) and not oracle.actor_release
    assert oracle.stabilizer_grasped and not oracle.actor_grasped and oracle.subtask == 0
    points = np.stack([oracle.stabilize_point_world, oracle.poor_point_world])
    assert env.task.in_stabilize_region(env, points).tolist() == [True, False]
    # The pixel oracle agrees with the overhead camera the renderer would use.
    cam = BudsEnv("pepper_grinder", cameras=("overhead",), depth=False)
    cam.reset(seed=0)
    uv, _ = cam.camera("overhead").project(oracle.stabilize_point_world)
    np.testing.assert_allclose(uv[0], oracle.stabilize_point_px, atol=1e-6)
    cam.close()
    env.close()


def test_progress_bounded_and_nothing_teleports():
    env = _env()
    env.reset(seed=6)
    task: PepperGrinder = env.task
    bodies = [task._body, task._top]
    prev = env.data.xpos[bodies].copy()
    worst = [0.0]
    progress = []

    def observe(obs, action, info):
        nonlocal prev
        now = env.data.xpos[bodies].copy()
        worst[0] = max(worst[0], float(np.linalg.norm(now - prev, axis=1).max()))
        prev = now
        progress.append(info["progress"])

    expert = task.make_actor_expert(np.random.default_rng(0))
    run_scripted_episode(env, "oracle", expert, observers=[observe])
    env.close()
    assert worst[0] < MAX_STEP_DISPLACEMENT_M
    assert max(progress) <= 1.0 and np.all(np.diff(progress) >= 0)


def test_variants_differ_in_dynamics_and_look():
    specs = {v: GRINDERS[v] for v in PepperGrinder.variants}
    assert len({(s.twist_friction_nm, s.body_mass, s.body_radius, s.surface_friction) for s in specs.values()}) == 3
    assert len({s.body_rgba for s in specs.values()}) == 3
    for variant, spec in specs.items():
        env = _env(variant)
        env.reset(seed=0)
        hinge = env.model.joint("grinder/twist")
        assert hinge.frictionloss[0] == pytest.approx(spec.twist_friction_nm)
        assert env.model.geom("grinder/body").size[0] == pytest.approx(spec.body_radius)
        assert env.task.oracle(env).stabilizer_grasped
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["easy", "hard"])
def test_oracle_succeeds_on_every_variant(variant):
    assert _episode("oracle", 3, variant).progress >= 0.95


def test_when_fk_looks_for_the_next_plate_no_arm_or_grinder_covers_a_plate():
    """Restabilizing, the actor parks and the stabilizer carries the grinder back to where it took it before the
    keypoint camera looks: held over the last plate, grinder and arms covered it and often the next plate too,
    and the next plate in colour order cannot be told from an image that does not show the plates."""
    env = BudsEnv("pepper_grinder", cameras=())
    env.reset(seed=10000)
    robot, looks = SimRobot(env, {}), []

    def at_stabilize(phase):  # the moment f^k looks
        if phase != "stabilize":
            return
        cam = env.camera(env.task.keypoint_camera)
        _, depth = env.render_camera(env.task.keypoint_camera)
        px, z = cam.project(np.stack([env.task.plate_point(k) for k in range(3)]))
        seen = depth[np.floor(px[:, 1]).astype(int), np.floor(px[:, 0]).astype(int)]
        looks.append(np.abs(seen - z) < 0.01)

    robot.roles.phase_listeners.append(at_stabilize)
    result = run_scripted_episode(env, "oracle", env.task.make_actor_expert(np.random.default_rng(0)), robot=robot)
    env.close()
    assert result.progress == 1.0
    assert len(looks) == 3, looks  # the first hold and two restabilizes
    assert np.all(looks), looks
