"""The robot-agnostic task spec: what every layer reads, apart from the simulated scene."""

import ast
from pathlib import Path

import numpy as np
import pytest

import buds.taskspec
from buds.errors import ConfigError, UnknownNameError
from buds.sim.task import Task, task_class, task_names
from buds.taskspec import TaskSpec


def test_the_spec_module_needs_no_simulator():
    tree = ast.parse(Path(buds.taskspec.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not any(m.startswith(("mujoco", "buds.sim", "torch")) for m in imported), imported


@pytest.mark.parametrize("name", task_names())
def test_every_task_is_a_spec_with_its_geometry(name):
    cls = task_class(name)
    assert issubclass(cls, TaskSpec) and issubclass(cls, Task) and cls.title
    spec = cls()
    for role in ("stabilizer", "actor"):
        point = spec.grasp_point_from_surface(np.array([0.0, 0.5, 0.0]), role)
        assert point.shape == (3,) and point[2] >= 0.0
    assert spec.park_position(spec.stabilizer_arm).shape == (3,) and spec.restabilizations >= 1


def test_start_conditions_are_checked_by_the_spec():
    class Toy(TaskSpec):
        name, starts = "toy", ("a", "b")

    assert Toy().start == "a" and Toy(start="b").start == "b"
    with pytest.raises(UnknownNameError, match="a, b"):
        Toy(start="c")
    with pytest.raises(ConfigError, match="no start conditions"):
        TaskSpec(start="a")
