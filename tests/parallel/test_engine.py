"""The job engine's local backends: results in job order, a killed worker's job rerun, errors at their turn."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from die import die_if_first

from buds.errors import ConfigError, UnknownNameError
from buds.parallel import WorkerDiedError, imap_jobs, run_jobs


def square(x: int) -> int:
    return x * x


def die_once(job: tuple[int, str]) -> int:
    """Square ``x``; job 2 kills its own process the first time (whoever creates the marker file)."""
    x, marker = job
    if x == 2:
        die_if_first(marker)
    return x * x


def die_always(x: int) -> int:
    if x == 1:
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def fail_at_three(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x


def pid(_: int) -> int:
    return os.getpid()


def unknown_camera(x: int) -> int:
    raise UnknownNameError("camera", f"cam{x}", ["overhead", "wrist"])


def test_local_backends_give_the_same_ordered_results():
    jobs = list(range(9))
    assert run_jobs(square, jobs) == run_jobs(square, jobs, workers=2) == [x * x for x in jobs]
    assert {p for p in run_jobs(pid, range(4), workers=2)} != {os.getpid()}, "the jobs ran in other processes"
    assert [i for i, _ in imap_jobs(square, iter(jobs), workers=2)] == jobs  # a lazy iterable, in order


def test_a_killed_worker_has_its_job_rerun(tmp_path):
    marker = tmp_path / "died"
    assert run_jobs(die_once, [(x, str(marker)) for x in range(5)], workers=2) == [0, 1, 4, 9, 16]
    assert marker.exists(), "job 2 killed its worker once"


def test_a_worker_that_keeps_dying_is_a_clear_error():
    with pytest.raises(WorkerDiedError, match=r"job 1: its worker process died .* rerun 1 time"):
        run_jobs(die_always, range(3), workers=2, retries=1)
    with pytest.raises(WorkerDiedError, match="not rerun"):
        run_jobs(die_always, range(3), workers=2, retries=0)


def test_a_jobs_error_comes_at_its_turn_and_past_the_end_never():
    for workers in (1, 2):
        with pytest.raises(ValueError, match="three"):
            run_jobs(fail_at_three, range(6), workers=workers)
        seen = []
        for index, result in imap_jobs(fail_at_three, range(6), workers=workers, lookahead=4):
            seen.append(result)
            if index == 2:  # the caller stops before job 3, which may already have failed in a worker
                break
        assert seen == [0, 1, 2]


def test_a_buds_error_from_a_worker_process_arrives_whole():
    # Raised in a worker, it crosses the process boundary by pickling: it used to arrive as a TypeError.
    with pytest.raises(UnknownNameError, match="unknown camera 'cam0'; valid cameras: overhead, wrist") as caught:
        run_jobs(unknown_camera, [0], workers=2)
    assert caught.value.valid == ["overhead", "wrist"]


def test_bad_settings_are_refused():
    with pytest.raises(ConfigError, match="workers=0"):
        run_jobs(square, [1], workers=0)
    with pytest.raises(ConfigError, match="retries=-1"):
        run_jobs(square, [1], retries=-1)


def test_a_local_run_imports_nothing_of_ray(tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from buds.collection import CollectConfig, run
        from buds.parallel import run_jobs
        assert run_jobs(abs, [-1, -2], workers=2) == [1, 2]
        run(CollectConfig(task="marker_cap", kind="keypoint", n=1, out={str(tmp_path / "kp.hdf5")!r},
                          width=64, height=48, workers=2, progress_bar=False))
        print("ray" in sys.modules)
        """
    )
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
    assert Path(tmp_path / "kp.hdf5").exists()


def test_ray_without_ray_installed_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ConfigError, match=r"buds\[cluster\]"):
        run_jobs(square, [1], ray_address="127.0.0.1:6379")


def test_buds_never_asks_ray_to_start_a_head():
    with pytest.raises(ConfigError, match="local|cluster"):
        run_jobs(square, [1], ray_address="local")
