"""The workcell environment: control accuracy, hold stiffness, determinism, bad input, gymnasium API, CLI."""

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import buds  # noqa: F401  (registers the environments)
from buds.cli.main import main as cli
from buds.errors import BudsError, InvalidActionError, SimulationError
from buds.geometry.rotations import axis_angle_to_matrix, rotation_angle
from buds.runtime.roles import Roles
from buds.sim.arms import SimArms
from buds.sim.env import BudsEnv
from buds.sim.workcell import R_DOWN


def _random_reachable_target(rng, env, arm):
    """A random pose over the table in front of ``arm``, in free space (pads clear of the table), that the IK
    can solve from home: that is what "reachable" means here."""
    sign = -1 if arm == "left" else 1
    kin, q_home = env.arms[arm].kin, env.arms[arm].q_home
    while True:
        pos = np.array([sign * rng.uniform(0.0, 0.35), rng.uniform(0.3, 0.8), rng.uniform(0.04, 0.3)])
        rot = axis_angle_to_matrix(rng.normal(size=3) * 0.25) @ R_DOWN
        if kin.solve(q_home, pos, rot, max_iters=200).converged(1e-4, 1e-3):
            return pos, rot


def test_200_reachable_targets_reached_within_2mm_and_1deg(box_env):
    env = box_env
    roles = Roles(SimArms(env))
    rng = np.random.default_rng(0)
    errors = []
    for i in range(200):
        arm = ("left", "right")[i % 2]
        pos, rot = _random_reachable_target(rng, env, arm)
        roles.move(arm, pos, rot, max_steps=40)
        roles.wait(5)  # settle
        tcp_pos, tcp_rot = env.tcp_pose(arm)
        errors.append((np.linalg.norm(tcp_pos - pos), np.degrees(rotation_angle(tcp_rot, rot))))
    errors = np.array(errors)
    assert errors[:, 0].max() < 0.002, errors[:, 0].max()
    assert errors[:, 1].max() < 1.0, errors[:, 1].max()


def test_unreachable_target_is_bounded_and_reported(box_env):
    env = box_env
    low, high = np.array([-0.5, 0.12, 0.005]), np.array([0.5, 0.9, 0.75])
    for target in ([2.5, 2.5, 2.5], [0.5, 0.9, 0.02], [-3.0, 0.0, 0.0]):
        report = env.set_arm_target("left", np.array(target))
        assert report.clipped_workspace == bool(np.any((np.array(target) < low) | (np.array(target) > high)))
        flagged = False
        for _ in range(10):
            flagged |= env.step_targets()["left"].unreachable
        pos, _ = env.tcp_pose("left")
        assert np.all(np.isfinite(env.data.qpos)) and np.all(np.isfinite(pos))
        assert np.all(pos > low - 0.01) and np.all(pos < high + 0.01), pos
        assert flagged or report.clipped_workspace, target
        if target == [0.5, 0.9, 0.02]:  # inside the box but beyond the left arm's reach
            assert flagged and not report.clipped_workspace
        env.set_arm_target("left", np.array([-0.2, 0.45, 0.3]))
        for _ in range(12):
            env.step_targets()
        np.testing.assert_allclose(env.tcp_pose("left")[0], [-0.2, 0.45, 0.3], atol=0.002)
    # Through the action interface: a target below the table is clipped and reported, never diverging.
    action = np.zeros(14, np.float32)
    action[2] = -0.05
    for _ in range(12):
        _, _, _, _, info = env.step(action)
    assert info["arms"]["left"]["clipped_workspace"]
    assert env.tcp_pose("left")[0][2] > 0.0


def test_hold_keeps_grasped_point_within_3mm_under_20N_push(box_env):
    env = box_env
    roles = Roles(SimArms(env))
    box = env.task.box_body
    result = roles.hold(env.data.xpos[box].copy())
    assert result.success and env.grasp.held["left"] == ["box"]
    roles.wait(3)
    start = env.data.xpos[box].copy()
    for direction in np.eye(3):
        env.data.xfrc_applied[box, :3] = 20.0 * direction
        moved = []
        for _ in range(20):  # 2 s at 10 Hz
            roles.wait()
            moved.append(np.linalg.norm(env.data.xpos[box] - start))
        assert max(moved) < 0.003, (direction, max(moved))
    env.data.xfrc_applied[box] = 0.0


def test_unheld_box_moves_under_the_same_push(box_env):
    env = box_env
    box = env.task.box_body
    start = env.data.xpos[box].copy()
    env.data.xfrc_applied[box, :3] = [20.0, 0.0, 0.0]
    Roles(SimArms(env)).wait(5)
    assert np.linalg.norm(env.data.xpos[box] - start) > 0.05


def test_same_seed_gives_identical_observations_over_50_random_steps():
    envs = [BudsEnv("test_box", cameras=("overhead", "wrist")) for _ in range(2)]
    obs = [e.reset(seed=42)[0] for e in envs]
    rng = np.random.default_rng(7)
    for _ in range(50):
        a = rng.uniform(-1, 1, 14).astype(np.float32) * envs[0].action_space.high
        obs = [e.step(a)[0] for e in envs]
        for key in obs[0]:
            np.testing.assert_array_equal(obs[0][key], obs[1][key], err_msg=key)
    other = BudsEnv("test_box", cameras=("overhead",))
    o_other, _ = other.reset(seed=43)
    assert not np.array_equal(o_other["overhead_rgb"], envs[0].reset(seed=42)[0]["overhead_rgb"])
    for e in (*envs, other):
        e.close()


def test_ee_pose_quaternions_never_flip_and_tcp_offset_is_right_minus_left():
    env = BudsEnv("test_box", cameras=())
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(1)
    previous = obs["ee_pose"]
    for _ in range(30):  # small random rotations about the gripper-down pose, where w crosses 0
        a = np.zeros(14, np.float32)
        a[3:6] = rng.normal(0, 0.1, 3)
        a[10:13] = rng.normal(0, 0.1, 3)
        obs = env.step(a)[0]
        for o in (3, 10):
            q0, q1 = previous[o : o + 4], obs["ee_pose"][o : o + 4]
            assert q0 @ q1 > 0.8, "consecutive quaternions of a slowly turning TCP point the same way"
        np.testing.assert_allclose(obs["tcp_offset"], obs["ee_pose"][7:10] - obs["ee_pose"][0:3], atol=1e-7)
        previous = obs["ee_pose"]
    env.close()


@pytest.mark.parametrize(
    "bad",
    [np.full(14, np.nan), np.r_[np.zeros(13), np.inf], np.zeros(7), np.zeros((2, 7)), "left", None],
    ids=["nan", "inf", "short", "matrix", "string", "none"],
)
def test_bad_action_raises_and_changes_nothing(box_env, bad):
    env = box_env
    qpos, time_s, steps = env.data.qpos.copy(), env.data.time, env.steps
    targets = {arm: env.arms[arm].target_pos.copy() for arm in env.arms}
    with pytest.raises(InvalidActionError) as excinfo:
        env.step(bad)
    assert isinstance(excinfo.value, BudsError)
    assert "action" in str(excinfo.value)
    np.testing.assert_array_equal(env.data.qpos, qpos)
    assert env.data.time == time_s and env.steps == steps
    for arm in env.arms:
        np.testing.assert_array_equal(env.arms[arm].target_pos, targets[arm])


def test_unstable_physics_ends_the_episode_instead_of_a_silent_reset(box_env):
    """MuJoCo resets the whole simulation on a huge velocity and goes on; the env must say so, not play on."""
    env = box_env
    env.step(np.zeros(env.action_space.shape, np.float32))
    box_dof = env.model.jnt_dofadr[env.model.body_jntadr[env.model.body("box").id]]
    env.data.qvel[box_dof] = 1e30
    with pytest.raises(SimulationError, match="unstable.*BADQVEL"):
        env.step(np.zeros(env.action_space.shape, np.float32))
    env.reset(seed=0)  # a new episode starts clean
    for _ in range(3):
        env.step(np.zeros(env.action_space.shape, np.float32))


def test_gymnasium_make_and_check_env_without_warnings():
    env = gym.make("buds/Workcell-v0")
    assert env.action_space.shape == (14,)
    obs, info = env.reset(seed=0)
    assert obs["proprio"].shape == (14,) and obs["overhead_rgb"].dtype == np.uint8
    assert set(info) >= {"progress", "is_success", "oracle"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert not [str(w.message) for w in caught]
    cam = env.unwrapped.camera("overhead")
    assert cam.K.shape == (3, 3) and cam.T_world_cam.shape == (4, 4) and (cam.width, cam.height) == (160, 120)
    env.close()


def test_cli_render_writes_every_camera(tmp_path):
    assert cli(["render", "--task", "workcell", "--seed", "1", "--size", "80x60", "--out", str(tmp_path)]) == 0
    cams = json.loads((tmp_path / "cameras.json").read_text())
    assert set(cams) == {"overhead", "side", "wrist"}
    for name, c in cams.items():
        assert np.array(c["K"]).shape == (3, 3) and np.array(c["T_world_cam"]).shape == (4, 4)
        assert (c["width"], c["height"]) == (80, 60)
        depth = np.load(tmp_path / f"{name}_depth.npy")
        assert depth.shape == (60, 80) and depth.dtype == np.float32 and (depth > 0).mean() > 0.5
        assert (tmp_path / f"{name}_rgb.png").stat().st_size > 0 and (tmp_path / f"{name}_depth.png").exists()


def test_cli_unknown_names_list_valid_ones(tmp_path, capsys):
    assert cli(["render", "--task", "kitchen", "--out", str(tmp_path)]) == 2
    assert "valid tasks" in capsys.readouterr().err
    assert cli(["render", "--task", "workcell", "--cameras", "ceiling", "--out", str(tmp_path)]) == 2
    assert "valid cameras: overhead, side, wrist" in capsys.readouterr().err


def test_cli_bench_prints_the_figures(capsys):
    assert cli(["bench", "sim", "--task", "workcell", "--steps", "6", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    for key in (
        "control_steps_per_s",
        "physics_steps_per_s",
        "realtime_factor",
        "render_ms_per_frame",
        "ik_ms_per_step",
    ):
        assert figures[key] > 0
