"""The Ray backend on a Ray cluster of this machine (a head and one worker node, see conftest.py): the same
dataset and evaluation trials as the local run with the same seeds, and a killed Ray worker's episode rerun."""

from __future__ import annotations

from pathlib import Path

import pytest
from h5same import assert_same_dataset

from buds.collection import CollectConfig, run
from buds.data.restab import read_restab_set
from buds.data.validate import validate
from buds.evaluation import evaluate
from buds.evaluation.evaluate import EvalConfig

pytestmark = pytest.mark.slow
HERE = Path(__file__).parent
SIZE = dict(width=64, height=48)


def test_collection_and_evaluation_on_ray_equal_the_local_run(ray_cluster, tmp_path):
    base = dict(task="marker_cap", kind="restab", n=2, progress_bar=False, **SIZE)
    local = run(CollectConfig(out=tmp_path / "local.hdf5", **base))
    on_ray = run(CollectConfig(out=tmp_path / "ray.hdf5", ray=ray_cluster.address, **base))
    assert on_ray["items"] == local["items"] == 2
    assert_same_dataset(tmp_path / "local.hdf5", tmp_path / "ray.hdf5")

    trials = dict(task="marker_cap", method="oracle", trials=3, max_steps=40, **SIZE)
    local_eval = evaluate.run(EvalConfig(**trials))
    ray_eval = evaluate.run(EvalConfig(ray=ray_cluster.address, **trials))
    assert ray_eval["trials"] == local_eval["trials"]
    assert [t["seed"] for t in ray_eval["trials"]] == [100_000, 100_001, 100_002]
    assert (ray_eval["mean"], ray_eval["failures"]) == (local_eval["mean"], local_eval["failures"])


def test_a_killed_ray_worker_has_its_episode_rerun(ray_cluster, tmp_path, monkeypatch):
    """The cluster's workers run ``marker_cap_dies_once`` (tests/parallel/dying_task.py), whose first episode
    SIGKILLs its Ray worker; Ray reruns that task, and the file is complete and valid."""
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("BUDS_TASK_MODULES", "dying_task")
    base = dict(task="marker_cap_dies_once", kind="restab", n=2, progress_bar=False, **SIZE)
    summary = run(CollectConfig(out=tmp_path / "ray.hdf5", ray=ray_cluster.address, **base))
    assert ray_cluster.marker.exists(), "a Ray worker killed itself"
    assert summary["items"] == 2 and validate(tmp_path / "ray.hdf5") == []
    assert len(set(read_restab_set(tmp_path / "ray.hdf5").episodes)) == 2
    run(CollectConfig(out=tmp_path / "local.hdf5", **base))  # this process has no marker to die by
    assert_same_dataset(tmp_path / "local.hdf5", tmp_path / "ray.hdf5")
