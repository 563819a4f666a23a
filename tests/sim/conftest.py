"""Shared fixtures for the simulator tests: a probe task with one graspable box."""

from __future__ import annotations

import numpy as np
import pytest

from buds.sim.task import Task, register_task
from buds.sim.workcell import TaskXml


@register_task("test_box")
class BoxProbe(Task):
    """A 0.3 kg box on the table at a seeded position (test-only task)."""

    max_steps = 1000

    def xml(self) -> TaskXml:
        return TaskXml(
            worldbody='<body name="box" pos="-0.1 0.5 0.03"><freejoint name="box"/>'
            '<geom type="box" size="0.02 0.05 0.03" mass="0.3" rgba="0.8 0.2 0.2 1" class="object"/></body>',
            graspable=("box",),
        )

    def bind(self, model) -> None:
        self.box_qpos = model.joint("box").qposadr[0]
        self.box_body = model.body("box").id

    def reset(self, env, rng: np.random.Generator) -> None:
        env.data.qpos[self.box_qpos : self.box_qpos + 2] = [rng.uniform(-0.2, 0.0), rng.uniform(0.4, 0.6)]

    def progress(self, env) -> float:
        return 0.0


@pytest.fixture
def box_env():
    from buds.sim.env import BudsEnv

    env = BudsEnv("test_box", cameras=(), depth=False)
    env.reset(seed=0)
    yield env
    env.close()
