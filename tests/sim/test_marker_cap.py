"""Marker Cap: the stabilizer matters, caps seat from contact, episodes are deterministic and well behaved."""

from __future__ import annotations

import numpy as np
import pytest

from buds.runtime.scripted import run_scripted_episode
from buds.sim.env import BudsEnv
from buds.sim.oracle import Oracle
from buds.sim.tasks.marker_cap import VARIANTS, MarkerCap

MAX_STEP_DISPLACEMENT_M = 0.03  # per control step; the actor moves at most 0.05 m, caps ride along at ≤ 6 mm


def _episode(condition: str, seed: int, variant: str = "train"):
    env = BudsEnv("marker_cap", variant=variant, cameras=(), depth=False)
    env.reset(seed=seed)
    task: MarkerCap = env.task
    bodies = np.concatenate([task._m_body, task._c_body])
    trace = {"prev": env.data.xpos[bodies].copy(), "max_step": 0.0, "max_progress": 0.0}

    def observe(obs, action, info):
        cur = env.data.xpos[bodies]
        trace["max_step"] = max(trace["max_step"], float(np.linalg.norm(cur - trace["prev"], axis=1).max()))
        trace["prev"] = cur.copy()
        trace["max_progress"] = max(trace["max_progress"], info["progress"])

    expert = task.make_actor_expert(np.random.default_rng(seed + 7919))
    result = run_scripted_episode(env, condition, expert, observers=[observe])
    env.close()
    return result, trace


@pytest.mark.parametrize("seed", [0, 1])
def test_oracle_caps_all_three_without_teleporting(seed):
    result, trace = _episode("oracle", seed)
    assert result.progress >= 0.95, result
    assert result.restabilizations == 2
    # Restab rollouts delay each of the task's restabilizes in turn: a count below the scripted one left f^r
    # without a single positive frame of the second (Marker Cap: every third-cap grasp under the old hold).
    assert MarkerCap().restabilizations == result.restabilizations
    assert trace["max_progress"] <= 1.0
    assert trace["max_step"] < MAX_STEP_DISPLACEMENT_M


@pytest.mark.slow
@pytest.mark.parametrize("condition", ["none", "poor"])
@pytest.mark.parametrize("seed", [0, 1])
def test_without_a_good_hold_no_cap_seats(condition, seed):
    result, trace = _episode(condition, seed)
    assert result.progress == 0.0, (condition, result)
    assert trace["max_step"] < MAX_STEP_DISPLACEMENT_M


def test_unheld_marker_slides_away_instead_of_taking_the_cap():
    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=0)
    task: MarkerCap = env.task
    start = env.data.xpos[task._m_body[0]].copy()
    run_scripted_episode(env, "none", task.make_actor_expert(np.random.default_rng(0)), max_steps=120)
    moved = np.linalg.norm(env.data.xpos[task._m_body[0]] - start)
    assert moved > 0.02 and not task.seated.any()
    assert abs(env.data.qpos[task._plug_qpos[0]]) < 1e-3  # the press-fit never gave way
    env.close()


def test_oracle_contract():
    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=0)
    oracle = env.task.oracle(env)
    assert isinstance(oracle, Oracle) and not oracle.actor_release
    region = env.task.in_stabilize_region(env, np.stack([oracle.stabilize_point_world, oracle.poor_point_world]))
    assert region.tolist() == [True, False]
    u, v = oracle.stabilize_point_px
    cam = env.camera(env.task.keypoint_camera)  # 640×480: Marker Cap's keypoint_min_width
    assert (cam.width, cam.height) == (640, 480) and 0 <= u < cam.width and 0 <= v < cam.height
    assert oracle.subtask == 0 and not oracle.restabilize_needed
    env.close()


def test_a_cap_seen_through_the_stabilizers_arm_is_grasped_on_the_table():
    """The overhead camera sees the stabilizer's arm (0.44 m up) at the third cap's pixel: the deprojected point moves
    down the camera ray to the caps' height, and the actor grasps at the cap, not 40 cm above and beside it."""
    from buds.runtime.sim_robot import SimRobot

    env = BudsEnv("marker_cap", cameras=(), depth=False)
    obs, _ = env.reset(seed=0)
    cap = env.task.cap_grasp_point(env.data, 2)
    origin = env.camera(env.task.keypoint_camera).T_world_cam[:3, 3]
    on_arm = origin + (0.44 - origin[2]) / (cap[2] - origin[2]) * (cap - origin)  # the same pixel, 0.44 m up
    point = SimRobot(env, obs).grasp_point(on_arm, "actor")
    assert np.linalg.norm(point[:2] - cap[:2]) < 0.002 and point[2] < 0.03
    assert np.allclose(SimRobot(env, obs).grasp_point(cap, "actor")[:2], cap[:2])  # a point on the cap stays
    env.close()


def test_variants_differ_in_dynamics_and_look():
    specs = [VARIANTS[v] for v in MarkerCap.variants]
    for field in ("length", "radius", "mass", "friction", "fit_force", "body_rgba"):
        assert len({getattr(s, field) for s in specs}) == len(specs), field
    for variant in MarkerCap.variants:
        env = BudsEnv("marker_cap", variant=variant, cameras=(), depth=False)
        env.reset(seed=0)
        plug = env.model.joint("marker0/plug").id
        assert env.model.dof_frictionloss[env.model.jnt_dofadr[plug]] == pytest.approx(VARIANTS[variant].fit_force)
        env.close()


def test_grasps_from_seen_surfaces_close_at_the_oracle_height():
    """Deprojected overhead pixels of the hold and the cap land on round surfaces a few mm low; both grasps still
    close at the task's grasp heights (within 0.5 mm), where the oracle's do."""
    env = BudsEnv("marker_cap", cameras=("overhead",))
    obs, _ = env.reset(seed=100001)
    oracle = env.task.oracle(env)
    cam = env.camera("overhead")
    for key, role in (("stabilize_point", "stabilizer"), ("actor_grasp", "actor")):
        surface = cam.deproject_pixel(oracle.point(key)[1], obs["overhead_depth"])
        grasp = env.task.grasp_point_from_surface(surface, role)
        assert abs(grasp[2] - oracle.point(key)[0][2]) < 5e-4, (key, grasp, oracle.point(key)[0])
        assert np.linalg.norm(grasp[:2] - oracle.point(key)[0][:2]) < 0.003
    env.close()


def test_noisy_experts_labels_line_up_on_the_axis_while_its_approach_is_aimed_off_it():
    """DART for the line-up: the demonstrating expert executes an approach aimed off the marker's axis, so its demos
    visit off-axis states, but every recorded approach label heads for the axis. Labels that followed the aim would
    teach π^a an offset it cannot see (the aim is drawn per segment) instead of the correction back to the axis."""
    env = BudsEnv("marker_cap", cameras=(), depth=False)
    env.reset(seed=3)
    task: MarkerCap = env.task
    expert = task.make_actor_expert(np.random.default_rng(3 + 7919), noise=task.demo_noise)
    across = []  # horizontal offset from the axis (m) before the step and after the label's step, in the last approach phase
    act = expert.action

    def action(scene):
        phase = expert.phase
        executed = act(scene)
        i = task._held_index(scene, task.actor_arm, task._cap_names)
        if phase == 2 and expert.phase == 2 and i is not None:
            side = np.cross([0.0, 0.0, 1.0], scene.data.xmat[task._m_body[i]].reshape(3, 3)[:, 0])
            tip, mouth = scene.data.site_xpos[task._tip_site[i]], scene.data.site_xpos[task._mouth_site[i]]
            across.append([abs((p - tip) @ side) / np.linalg.norm(side) for p in (mouth, mouth + expert.clean_action)])
        return executed

    expert.action = action
    result = run_scripted_episode(env, "oracle", expert)
    env.close()
    before, after = np.array(across).T
    assert result.progress >= 0.95, result
    assert before.max() > 0.002  # the executed approach went off the axis
    assert np.all(after <= before + 1e-9) and after.mean() < 0.8 * before.mean()
