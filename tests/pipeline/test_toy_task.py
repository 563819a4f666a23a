"""The task registry is the single source: a task registered from outside buds runs through gymnasium,
``buds check-task``, collection, ``buds reproduce --preset tiny`` and the report, with no other file edited."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

HERE = Path(__file__).parent


@pytest.fixture
def toy(monkeypatch):
    monkeypatch.setenv("BUDS_TASK_MODULES", "toy_task")
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    from buds.sim.registration import register_envs
    from buds.sim.task import task_names

    register_envs()
    assert "toy_markers" in task_names("benchmark")
    return "toy_markers"


def test_gym_make_and_start_conditions(toy):
    env = gym.make("buds/ToyMarkers-v0", start="far", width=32, height=24)
    obs, info = env.reset(seed=0)
    assert env.unwrapped.task.start == "far" and env.unwrapped.task.title == "Toy Markers"
    near = gym.make("buds/ToyMarkers-v0", width=32, height=24).unwrapped
    near.reset(seed=0)
    assert near.task.start == "near"  # the first start is the default
    shift = env.unwrapped.data.xpos[env.unwrapped.task._m_body] - near.data.xpos[near.task._m_body]
    np.testing.assert_allclose(shift[:, 1], 0.01, atol=2e-3)
    env.close()
    near.close()


def test_check_task_command_runs_the_toy_task(toy):
    done = subprocess.run(
        [sys.executable, "-m", "buds.cli.main", "check-task", "--task", toy, "--start", "far", "--trials", "1"]
        + ["--conditions", "oracle,none", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["start"] == "far"
    assert result["conditions"]["oracle"]["mean"] > 0.6 > result["conditions"]["none"]["mean"]


def test_keypoint_data_comes_from_every_keypoint_variant(toy, tmp_path, monkeypatch):
    """Regression: collection read an attribute no task defined, so keypoint images came from one variant only."""
    from buds.collection import collect as collect_module
    from buds.collection import run as collect

    seen = []
    reset = collect_module.BudsEnv.reset

    def spy(self, *args, **kwargs):
        seen.append(self.task.variant)
        return reset(self, *args, **kwargs)

    monkeypatch.setattr(collect_module.BudsEnv, "reset", spy)
    collect(collect_module.CollectConfig(task=toy, kind="keypoint", out=tmp_path / "kp.hdf5", n=6, width=64, height=48))
    assert set(seen) == {"train", "easy"}, seen


@pytest.mark.slow
def test_reproduce_tiny_and_the_report_derive_from_the_registry(toy, tmp_path):
    from buds.pipeline.reproduce import ReproduceConfig, run

    out = tmp_path / "rep"
    config = ReproduceConfig(
        tasks=(toy,), preset="tiny", out=out, workers=1, videos=False, only_methods=("oracle", "buds"), progress=False
    )
    results = run(config)
    rows = {(r["method"], r["start"]) for r in results["rows"]}
    assert rows == {(m, s) for m in ("oracle", "buds") for s in ("near", "far")}  # a row per start, from the task
    trained = {p.name for p in (out / "models" / toy).iterdir() if (p / "model.safetensors").exists()}
    assert trained == {"keypoint", "grasp", "restab", "acting"}  # what BUDS loads, nothing else
    assert results["versions"]["mujoco"] and results["versions"]["buds_commit"]
    report = (out / "report.md").read_text()
    assert "| Toy Markers (Near) |" in report and "| Toy Markers (Far) |" in report
    assert "Table 2" in report and "no task with out-of-distribution objects" in report  # not tagged ood
