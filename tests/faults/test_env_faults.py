"""The environment refuses what it cannot do: bad image sizes, options a task does not have, complex actions,
use after close."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import buds  # noqa: F401  (registers the environments)
from buds.errors import ConfigError, InvalidActionError


@pytest.mark.parametrize("size", [dict(width=-5), dict(height=0), dict(width=100_000), dict(width=64.5)])
def test_gym_make_bad_size(size):
    with pytest.raises(ConfigError, match="width|height"):
        gym.make("buds/Workcell-v0", **size)


def test_start_on_a_task_without_starts():
    with pytest.raises(ConfigError, match="start"):
        gym.make("buds/MarkerCap-v0", start="clean")


@pytest.fixture
def env():
    env = gym.make("buds/Workcell-v0", width=32, height=24).unwrapped
    env.reset(seed=0)
    yield env
    env.close()


def test_complex_action_refused(env):
    before = env.data.qpos.copy()
    with pytest.raises(InvalidActionError, match="complex"):
        env.step(np.zeros(14) + 0.01j)
    np.testing.assert_array_equal(env.data.qpos, before)
    assert env.steps == 0


def test_step_and_reset_after_close_refused(env):
    env.close()
    with pytest.raises(InvalidActionError, match="closed"):
        env.step(np.zeros(14, np.float32))
    with pytest.raises(InvalidActionError, match="closed"):
        env.reset(seed=0)
