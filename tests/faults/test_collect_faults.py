"""``buds collect`` on an existing file: refused unless ``--resume`` or ``--overwrite``; a resume after a SIGKILL
neither loses nor duplicates data; one writer per file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from buds.collection import CollectConfig, run
from buds.data.keypoints import read_keypoint_set
from buds.data.lock import WriterLock
from buds.data.validate import validate
from buds.errors import ConfigError, LockError
from faults.files import digest

TASK = "marker_cap"


def _collect(out, n, **kw):
    return run(CollectConfig(task=TASK, kind="keypoint", out=out, n=n, width=32, height=24, progress_bar=False, **kw))


def _seeds(path) -> list[int]:
    return read_keypoint_set(path).seeds.tolist()


def test_rerun_on_an_existing_file_is_refused_and_changes_nothing(tmp_path, fails_cleanly):
    out = tmp_path / "kp.hdf5"
    _collect(out, 2)
    before = digest(out)
    argv = ["collect", "--task", TASK, "--kind", "keypoint", "--n", "2", "--size", "32x24", "--out", out]
    fails_cleanly(*argv, expect=("exists", "--resume", "--overwrite"))
    assert digest(out) == before


def test_resume_continues_at_the_next_unused_seed_as_an_uninterrupted_run(tmp_path):
    straight, resumed = tmp_path / "straight.hdf5", tmp_path / "resumed.hdf5"
    _collect(straight, 4)
    _collect(resumed, 2)
    summary = _collect(resumed, 4, resume=True)
    assert summary["items"] == 4  # the last seed was redone: it may have been cut short
    a, b = read_keypoint_set(straight), read_keypoint_set(resumed)
    assert b.seeds.tolist() == a.seeds.tolist()
    np.testing.assert_array_equal(a.images, b.images)
    np.testing.assert_array_equal(a.keypoints, b.keypoints)
    assert validate(resumed) == []
    assert _collect(resumed, 4, resume=True)["new_items"] == 0, "a complete file gets nothing more"


def test_resume_refuses_a_file_collected_with_other_settings(tmp_path):
    out = tmp_path / "kp.hdf5"
    _collect(out, 1)
    before = digest(out)
    with pytest.raises(ConfigError, match="image_size"):
        run(CollectConfig(task=TASK, kind="keypoint", out=out, n=3, width=64, height=48, resume=True))
    assert digest(out) == before


def test_overwrite_replaces_only_when_told(tmp_path):
    out = tmp_path / "kp.hdf5"
    _collect(out, 3)
    assert _collect(out, 1, overwrite=True)["items"] == 1
    assert len(_seeds(out)) == 1


@pytest.mark.slow
def test_sigkill_during_collection_then_resume_loses_and_duplicates_nothing(tmp_path):
    out = tmp_path / "kp.hdf5"
    argv = [sys.executable, "-m", "buds.cli.main", "collect", "--task", TASK, "--kind", "keypoint", "--n", "8"]
    argv += ["--size", "32x24", "--out", str(out)]
    proc = subprocess.Popen(argv, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while _count(out) < 2:
        assert proc.poll() is None, "collection finished before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    kept = _seeds(out)
    assert 2 <= len(kept) < 8
    assert subprocess.run([*argv, "--resume"], stderr=subprocess.DEVNULL).returncode == 0
    assert validate(out) == []
    ks = read_keypoint_set(out)
    assert len(ks) == 8 and set(kept) <= set(ks.seeds.tolist()), "no seed on disk is lost"
    images = {ks.images[i].tobytes() for i in range(len(ks))}
    assert len(images) == 8, "no image is recorded twice"
    straight = read_keypoint_set(_collect(tmp_path / "straight.hdf5", 8)["out"])  # as if never killed:
    assert straight.seeds.tolist() == ks.seeds.tolist()
    np.testing.assert_allclose(straight.keypoints, ks.keypoints, atol=1e-4)
    # Software GL in another process may round a few pixels differently (seen: 11 of 18432 values by 1).
    diff = np.abs(straight.images.astype(int) - ks.images.astype(int))
    assert diff.max() <= 2 and (diff > 0).mean() < 0.01


def _count(path) -> int:
    """Samples on disk now (0 while the writer has the file open or it does not exist yet)."""
    try:
        with h5py.File(path, "r") as f:
            return len([n for n in f["data"] if n.startswith("sample_")])
    except (OSError, KeyError):
        return 0


def test_one_writer_per_file_names_the_holder(tmp_path):
    out = tmp_path / "kp.hdf5"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from buds.data.lock import WriterLock\n"
            "with WriterLock(sys.argv[1]):\n    print('locked', flush=True); time.sleep(60)",
            str(out),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(LockError, match=rf"pid {holder.pid} on .*WriterLock|pid {holder.pid} on "):
            _collect(out, 1)
        assert not out.exists(), "the refused writer wrote nothing"
    finally:
        holder.kill()
        holder.wait()
    _collect(out, 1)  # the kernel released the killed holder's lock
    assert len(_seeds(out)) == 1


def test_one_reproduce_per_output_folder(tmp_path, fails_cleanly):
    out = tmp_path / "run"
    out.mkdir()
    with WriterLock(out):
        err = fails_cleanly(
            "reproduce", "--preset", "tiny", "--out", out, expect=("another buds process", f"pid {os.getpid()}")
        )
    assert "writing it" in err
    assert sorted(p.name for p in out.iterdir()) == [], "nothing was collected"


def test_validate_flags_data_recorded_twice(tmp_path):
    """What a rerun of the old ``collect`` left (the same episodes appended again) no longer validates."""
    from buds.data.synthetic import write_episodes, write_keypoint_set

    for path, group in (
        (write_keypoint_set(tmp_path / "kp.hdf5", n=3, size=(32, 24)), "sample"),
        (write_episodes(tmp_path / "ep.hdf5", episodes=3, steps=3, size=(32, 24)), "demo"),
    ):
        with h5py.File(path, "a") as f:
            f.copy(f[f"data/{group}_0"], f["data"], name=f"{group}_3")
        problems = [str(p) for p in validate(path)]
        assert any(p.startswith(f"data/{group}_3: byte-identical to data/{group}_0") for p in problems), problems
