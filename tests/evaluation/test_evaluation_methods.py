"""Every method loads from a models folder and runs; parallel workers reproduce the in-process result."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from buds.errors import CheckpointError, UnknownNameError
from buds.evaluation import EvalConfig, run
from buds.evaluation.methods import ABLATIONS, check_method, demo_method, load_method, model_parts
from buds.policy.oracle import ExpertActing, OracleGraspPoint, OracleRestab, OracleStabilizePoint
from buds.sim.env import BudsEnv
from buds.sim.task import make_task

TASK = "workcell"


@pytest.mark.slow
@pytest.mark.parametrize("method", ["bc-stabilizer", "no-restable", "buds-40demo"])
def test_every_method_loads_and_runs(models, method):
    result = run(EvalConfig(task=TASK, method=method, models=str(models), trials=1, max_steps=6, width=64, height=48))
    assert result["method"] == method and len(result["trials"]) == 1


@pytest.mark.slow
def test_parallel_workers_match_in_process(models):
    base = dict(task=TASK, method="buds", models=str(models), trials=2, max_steps=20, width=64, height=48)
    serial, parallel = run(EvalConfig(**base)), run(EvalConfig(**base, workers=2))
    assert [t["progress"] for t in serial["trials"]] == [t["progress"] for t in parallel["trials"]]
    assert [t["steps"] for t in serial["trials"]] == [t["steps"] for t in parallel["trials"]]


@pytest.mark.parametrize("method", list(ABLATIONS))
def test_an_ablation_replaces_exactly_its_part_by_the_oracle(models, tmp_path, method):
    """The replaced part's folder is not needed; that slot holds the oracle, every other slot the learned part."""
    part = ABLATIONS[method]
    root = tmp_path / "models"
    shutil.copytree(models / TASK, root / "probe_box")  # a task with a scripted actor (conftest.py)
    shutil.rmtree(root / "probe_box" / part)
    task = make_task("probe_box")
    loaded = load_method(method, root, task)
    env = BudsEnv(task, width=64, height=48, cameras=loaded.cameras())
    try:
        env.reset(seed=0)
        c = loaded.components(env, np.random.default_rng(0))
    finally:
        env.close()
    oracle = {
        "keypoint": isinstance(c.keypoint, OracleStabilizePoint) and c.keypoint.pixels_only,
        "grasp": isinstance(c.grasp, OracleGraspPoint) and c.grasp.pixels_only,
        "restab": isinstance(c.restab, OracleRestab),
        "acting": isinstance(c.acting, ExpertActing),
    }
    assert oracle == {p: p == part for p in oracle}
    assert loaded.loop_config.reset_after_restab == (part != "acting")  # the expert keeps its state


@pytest.mark.slow
def test_an_ablation_runs_an_episode(models):
    result = run(
        EvalConfig(
            task=TASK, method="buds+oracle-restab", models=str(models), trials=1, max_steps=6, width=64, height=48
        )
    )
    assert result["method"] == "buds+oracle-restab" and len(result["trials"]) == 1


def test_buds_on_n_demos_is_one_rule_whose_40_is_table_2s_40_demo(models, tmp_path):
    assert model_parts("buds-5demo") == ("keypoint", "restab", "acting_5")
    assert model_parts("buds-40demo") == ("keypoint", "restab", "acting_40")  # listed in METHODS, the same rule
    assert model_parts("buds-20demo") == model_parts("buds") and demo_method(20) == "buds"
    for bad in ("buds-0demo", "buds-05demo", "buds-demo", "bud-5demo"):
        with pytest.raises(UnknownNameError, match="buds-<N>demo"):
            check_method(bad)
    with pytest.raises(UnknownNameError):
        EvalConfig(task=TASK, method="buds-0demo")
    root = tmp_path / "models"
    shutil.copytree(models / TASK, root / TASK)
    with pytest.raises(CheckpointError, match="acting_5"):
        load_method("buds-5demo", root, make_task(TASK))
    shutil.copytree(root / TASK / "acting_40", root / TASK / "acting_5")
    assert set(load_method("buds-5demo", root, make_task(TASK)).learned) == {"acting", "grasp", "restab", "keypoint"}
