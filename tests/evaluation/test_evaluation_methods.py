"""Every method loads from a models folder and runs; parallel workers reproduce the in-process result."""

from __future__ import annotations

import pytest

from buds.evaluation import EvalConfig, run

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
