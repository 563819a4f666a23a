"""Collection episodes as jobs: two worker processes write the file one process writes, a resume included, and
a worker killed mid-episode has its episode rerun."""

from __future__ import annotations

from pathlib import Path

import pytest
from h5same import assert_same_dataset

from buds.cli.main import main
from buds.collection import CollectConfig, run
from buds.data.episodes import read_episodes
from buds.data.validate import validate

pytestmark = pytest.mark.slow
HERE = Path(__file__).parent


def _collect_cli(out: Path, n: int, *extra: str) -> None:
    argv = ["collect", "--task", "marker_cap", "--kind", "acting", "--n", str(n), "--size", "64x48", "--out", str(out)]
    assert main([*argv, *extra]) == 0


def test_two_workers_write_the_file_of_one(tmp_path):
    """Marker Cap's acting episodes give up to three demos each: the episodes the second worker ran past the last
    one needed are discarded, and --n 2 stops inside an episode, whose demos the resume then redoes."""
    one, two, resumed = tmp_path / "one.hdf5", tmp_path / "two.hdf5", tmp_path / "resumed.hdf5"
    _collect_cli(one, 3)
    _collect_cli(two, 3, "--workers", "2")
    assert_same_dataset(one, two)
    assert len(read_episodes(two)) == 3 and validate(two) == []
    _collect_cli(resumed, 2, "--workers", "2")
    assert len(read_episodes(resumed)) == 2
    _collect_cli(resumed, 3, "--workers", "2", "--resume")
    assert_same_dataset(one, resumed)


def test_a_killed_worker_has_its_episode_rerun_and_no_partial_episode_is_written(tmp_path, monkeypatch):
    marker = tmp_path / "died"
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setenv("BUDS_TASK_MODULES", "dying_task")  # the spawned workers import it too
    monkeypatch.setenv("BUDS_TEST_DIE_MARKER", str(marker))  # only workers reset: this process never dies
    base = dict(task="marker_cap_dies_once", kind="restab", n=2, width=64, height=48, progress_bar=False)
    killed = run(CollectConfig(out=tmp_path / "killed.hdf5", workers=2, **base))
    assert marker.exists(), "a worker killed itself in its first episode"
    assert killed["items"] == 2 and validate(tmp_path / "killed.hdf5") == []
    straight = run(CollectConfig(out=tmp_path / "straight.hdf5", **base))  # the marker exists: nobody dies
    assert straight["episodes"] == killed["episodes"]
    assert_same_dataset(tmp_path / "straight.hdf5", tmp_path / "killed.hdf5")
