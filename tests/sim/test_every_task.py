"""Smoke test over every registered task: it builds, resets, steps, and keeps the oracle contract."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from buds.sim.env import BudsEnv
from buds.sim.registration import ENV_IDS
from buds.sim.task import ORACLE_KEYS, task_names

TASKS = [t for t in task_names() if not t.startswith("test_") and t != "workcell"]


def test_the_four_paper_tasks_are_registered():
    assert set(TASKS) >= {"pepper_grinder", "jacket_zip", "marker_cap", "cut_vegetable"}


@pytest.mark.parametrize("name", TASKS)
def test_task_steps_and_keeps_the_oracle_contract(name):
    env = BudsEnv(name, cameras=(env_camera := "overhead",), width=80, height=60)
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    oracle = info["oracle"]
    assert set(ORACLE_KEYS) <= set(oracle), set(ORACLE_KEYS) - set(oracle)
    assert np.asarray(oracle["stabilize_point_world"]).shape == (3,)
    u, v = oracle["stabilize_point_px"]
    assert 0 <= u < 80 and 0 <= v < 60, "the stabilizing point is in the keypoint camera's view"
    assert env.task.in_stabilize_region(env, np.asarray(oracle["stabilize_point_world"])[None])[0]
    assert not env.task.in_stabilize_region(env, np.asarray(oracle["poor_point_world"])[None])[0]
    assert env.task.policy_cameras and env.task.actor_space in ("xyz", "rpy") and env_camera == env.task.keypoint_camera
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(14, np.float32))
    assert 0.0 <= info["progress"] <= 1.0 and np.isfinite(reward)
    env.close()


@pytest.mark.parametrize("env_id", sorted(i for i, t in ENV_IDS.items() if t in TASKS))
def test_gymnasium_check_env_passes_without_warnings(env_id):
    env = gym.make(f"buds:{env_id}", width=32, height=24).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    env.close()
    assert not caught, [str(w.message) for w in caught]
