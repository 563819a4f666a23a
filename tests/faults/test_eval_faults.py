"""An evaluation survives a trial that raises (recorded as that trial's failure) and refuses to count anything
when a worker process is killed."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from buds.evaluation import evaluate
from buds.evaluation.evaluate import EvalConfig
from buds.evaluation.methods import Method

SMALL = dict(task="marker_cap", method="oracle", width=32, height=24, max_steps=3)


def test_a_trial_that_raises_is_recorded_and_the_others_run(monkeypatch):
    real = Method.components
    calls = []

    def flaky(self, env, rng):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("components exploded")
        return real(self, env, rng)

    monkeypatch.setattr(Method, "components", flaky)
    result = evaluate.run(EvalConfig(trials=2, **SMALL))
    first, second = result["trials"]
    assert first["failure"] == "error" and first["end_cause"] == "exception"
    assert first["reason"] == "RuntimeError: components exploded"
    assert second["end_cause"] == "budget" and second["steps"] >= 3, "the next trial ran in full"
    assert result["failures"]["error"] == 1


def _spawned_workers() -> list[int]:
    """Pids of this process's multiprocessing (spawn) children."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == os.getpid() and b"spawn_main" in cmdline:
            pids.append(int(entry.name))
    return pids


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").exists(), reason="finds worker processes through /proc (Linux)")
def test_sigkill_of_a_worker_counts_no_partial_result(tmp_path, fails_cleanly):
    out = tmp_path / "row.json"
    killed = []

    def kill_a_worker():  # once a worker has had time to start its trials (a full Marker Cap episode each)
        deadline, seen = time.monotonic() + 120, None
        while not killed and time.monotonic() < deadline:
            workers = _spawned_workers()
            seen = seen or (time.monotonic() if workers else None)
            if workers and time.monotonic() - seen > 3.0:
                os.kill(workers[0], signal.SIGKILL)
                killed.append(workers[0])
            time.sleep(0.05)

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    try:
        # --no-progress: the bar of finished trials, drawn before the death, is not the error's one line
        argv = [
            "eval",
            "--task",
            "marker_cap",
            "--method",
            "oracle",
            "--trials",
            "4",
            "--workers",
            "2",
            "--no-progress",
        ]
        fails_cleanly(*argv, "--width", "32", "--height", "24", "--out", out, expect=("worker process died",))
    finally:
        killer.join()
    assert killed, "a worker was killed"
    assert not out.exists(), "no partial result was written"
