"""Smoke test over every registered task: it builds, resets, steps, and keeps the oracle contract."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from buds.runtime.scripted import CONDITIONS, run_scripted_episode
from buds.sim.env import BudsEnv
from buds.sim.oracle import Oracle
from buds.sim.registration import env_ids
from buds.sim.task import make_task, task_names

TASKS = task_names("benchmark")


def test_the_four_paper_tasks_are_registered():
    assert set(TASKS) >= {"pepper_grinder", "jacket_zip", "marker_cap", "cut_vegetable"}


@pytest.mark.parametrize("name", TASKS)
def test_task_steps_and_keeps_the_oracle_contract(name):
    env = BudsEnv(name, cameras=(env_camera := "overhead",), width=80, height=60)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    oracle = info["oracle"]
    assert isinstance(oracle, Oracle)
    assert oracle.stabilize_point_world.shape == (3,) and oracle.actor_grasp_px.shape == (2,)
    u, v = oracle.stabilize_point_px
    cam = env.camera(env.task.keypoint_camera)  # its own size: at least the task's keypoint_min_width
    assert cam.width == 80 * env.task.keypoint_image_scale(80) and obs["overhead_rgb"].shape[1] == cam.width
    assert 0 <= u < cam.width and 0 <= v < cam.height, "the stabilizing point is in the keypoint camera's view"
    assert env.task.in_stabilize_region(env, np.asarray(oracle.stabilize_point_world)[None])[0]
    assert not env.task.in_stabilize_region(env, np.asarray(oracle.poor_point_world)[None])[0]
    assert env.task.policy_cameras and env.task.actor_space in ("xyz", "rpy") and env_camera == env.task.keypoint_camera
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(14, np.float32))
    assert 0.0 <= info["progress"] <= 1.0 and np.isfinite(reward)
    env.close()


@pytest.mark.parametrize("env_id", sorted(i for i, t in env_ids().items() if t in TASKS))
def test_gymnasium_check_env_passes_without_warnings(env_id):
    env = gym.make(f"buds:{env_id}", width=32, height=24).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    env.close()
    assert not caught, [str(w.message) for w in caught]


def _free_bodies(model) -> np.ndarray:
    """Bodies with degrees of freedom hanging from the world: the task's objects (the arms hang from their bases)."""
    return np.array([b for b in range(1, model.nbody) if model.body_parentid[b] == 0 and model.body_dofnum[b] > 0])


def _rollout(name: str, condition: str, seed: int, steps: int) -> tuple[list[np.ndarray], float]:
    """qpos after every control step of a scripted episode, and the largest step of any free object (m)."""
    env = BudsEnv(name, cameras=(), depth=False)
    env.reset(seed=seed)
    bodies = _free_bodies(env.model)
    trace, worst, prev = [], [0.0], env.data.xpos[bodies].copy()

    def watch(obs, action, info):
        assert np.isfinite(env.data.qpos).all() and np.isfinite(env.data.qvel).all(), (name, condition, env.steps)
        now = env.data.xpos[bodies]
        worst[0] = max(worst[0], float(np.linalg.norm(now - prev, axis=1).max()))
        prev[:] = now
        trace.append(env.data.qpos.copy())

    expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919), noise=env.task.demo_noise)
    run_scripted_episode(env, condition, expert, observers=[watch], max_steps=steps)
    env.close()
    return trace, worst[0]


@pytest.mark.slow
@pytest.mark.parametrize("name", TASKS)
def test_every_condition_is_well_behaved_and_deterministic(name):
    """Under every stabilizer condition and several seeds: no NaN in qpos/qvel, no object moving further in one step
    than the task allows, and the same seed gives the same rollout, bit for bit."""
    limit = make_task(name).max_step_motion_m
    for seed in (0, 1, 2):
        for condition in CONDITIONS:
            trace, worst = _rollout(name, condition, seed, steps=120)
            assert trace, (name, condition, seed)
            assert worst < limit, (name, condition, seed, worst)
    again, _ = _rollout(name, "oracle", 2, steps=120)
    first, _ = _rollout(name, "oracle", 2, steps=120)
    assert len(again) == len(first)
    for a, b in zip(again, first, strict=True):
        np.testing.assert_array_equal(a, b)
