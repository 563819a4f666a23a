"""The trainings of a task, one after another in this process or side by side in ``parallel`` spawned processes.

The models of a task train independently of each other, so on cores that nothing else uses two one-thread
trainings side by side keep two cores busy. On this project's 2-core machine, shared with other work, they were
slower than one after the other (docs/pipeline.md), so ``buds reproduce`` defaults to ``--jobs 1``.

A job sets its own torch thread count (``TrainJob.threads``; ``buds reproduce`` gives each training one) wherever
it runs, because the count changes the result: the order of a multi-threaded reduction changes its rounding, and a
keypoint model trained on 2 threads differs from one trained on 1 by about 2e-5 in its weights. With the same
thread count a model is bitwise the same whether it trained alone in this process or beside another
(tests/pipeline).

With ``parallel=1`` the trainings run one after another in this process and the inner tqdm bars show. Side by
side, each training's output goes to ``train.log`` in its run folder and its tqdm bar is off (two bars from two
processes would overwrite each other); the pipeline's progress line says which training started and finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import multiprocessing as mp
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

from buds.data.atomic import atomic_write, atomic_write_text
from buds.errors import TrainingError
from buds.pipeline.clock import Clock


@dataclass(frozen=True)
class TrainJob:
    """One model to train: ``buds.training.preset_config(kind, preset, **overrides)`` (``overrides`` hold ``data``,
    ``out`` and the preset's changes); ``key`` names it in the pipeline; ``log``: a file for its printed output
    (empty: this process's stdout); ``threads``: torch threads it trains with (0: this process's count)."""

    key: str
    kind: str
    preset: str
    overrides: dict = field(default_factory=dict)
    log: str = ""
    threads: int = 0

    @property
    def out(self) -> Path:
        return Path(self.overrides["out"])


def train_job(job: TrainJob) -> dict:
    """Train ``job`` in this process; writes and returns its ``{"wall_s", "cpu_s", "threads"}``
    (``wall_s.json`` in the run folder)."""
    import torch

    from buds.training import preset_config
    from buds.training import run as train

    clock = Clock()
    config = preset_config(job.kind, job.preset, **job.overrides)
    threads = torch.get_num_threads()
    torch.set_num_threads(job.threads or threads)
    try:
        if job.log:
            Path(job.log).parent.mkdir(parents=True, exist_ok=True)
            # Line-buffered: `tail -f train.log` shows each epoch as it ends, not 8 KiB at a time.
            with open(job.log, "w", buffering=1) as log, contextlib.redirect_stdout(log):
                train(config)
        else:
            train(config)
    finally:
        torch.set_num_threads(threads)
    record = {**clock.record(), "threads": job.threads or threads}
    atomic_write_text(job.out / "wall_s.json", json.dumps(record))
    return record


def run_train_jobs(
    jobs: list[TrainJob],
    parallel: int,
    on_start: Callable[[TrainJob], None] = lambda job: None,
    on_finish: Callable[[TrainJob, dict], None] = lambda job, record: None,
) -> dict[str, dict]:
    """Train every job, ``parallel`` at a time; returns key -> its record.

    A job starts when a slot is free (so ``on_start`` is called when it really starts), in the order given: put
    the longest first for the shortest total. A single job trains in this process (no process to start).

    Raises:
        The first failed training's own error (``TrainingError``, ``DatasetError``, ...), or TrainingError when
        a training process died. The jobs not started are not run; the ones running are waited for.
    """
    records: dict[str, dict] = {}
    if parallel <= 1 or len(jobs) <= 1:  # a job sets its own threads, so this gives the same model as a process
        for job in jobs:
            on_start(job)
            records[job.key] = train_job(job)
            on_finish(job, records[job.key])
        return records
    pending = list(jobs)
    running: dict[Future, TrainJob] = {}
    with ProcessPoolExecutor(min(parallel, len(jobs)), mp_context=mp.get_context("spawn")) as pool:
        while pending or running:
            while pending and len(running) < parallel:
                job = pending.pop(0)
                on_start(job)
                running[pool.submit(train_job, job)] = job
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                job = running.pop(future)
                try:
                    records[job.key] = future.result()
                except BrokenProcessPool as exc:
                    raise TrainingError(
                        f"the process training {job.key} died (killed, or out of memory); rerun to train what "
                        "is not finished"
                    ) from exc
                except BaseException:
                    pending.clear()  # the running ones finish (the pool waits for them), no new one starts
                    raise
                on_finish(job, records[job.key])
    return records


def train_job_shipped(job: TrainJob) -> tuple[dict, dict[str, bytes]]:
    """Train ``job`` into a temporary folder of this process's machine and return its record and the run
    folder's files (path relative to it -> bytes, subfolders included: a point model's ``refine/``): what a Ray
    task sends back, so that only the pipeline's process writes under ``--out`` (:func:`write_shipped`). The
    dataset is read at ``job``'s path, which the node must see."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="buds-train-") as tmp:
        here = dataclasses.replace(
            job,
            overrides={**job.overrides, "out": str(Path(tmp) / "run")},
            log=str(Path(tmp) / "run" / "train.log") if job.log else "",
        )
        record = train_job(here)
        run = Path(tmp) / "run"
        return record, {p.relative_to(run).as_posix(): p.read_bytes() for p in run.rglob("*") if p.is_file()}


def write_shipped(job: TrainJob, files: dict[str, bytes]) -> None:
    """Write a run folder that :func:`train_job_shipped` sent back into ``job.out``; ``metrics.json``, the
    "finished" marker, last."""
    for name in sorted(files, key=lambda n: n == "metrics.json"):  # the top folder's metrics.json: the very last
        path = job.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda tmp, data=files[name]: tmp.write_bytes(data))
