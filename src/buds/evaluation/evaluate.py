"""``buds eval``: N trials of one method on one task, in parallel processes or on Ray, as one JSON-ready dict.

Result (fractions in [0, 1]; ``std`` is the population standard deviation over trials, as the paper's ±)::

    {"task", "variant", "start", "method", "mean", "std",
     "trials": [{"seed", "progress", "failure", "steps", "restabilizations"}],
     "failures": {label: count}, "latency_ms": {"median", "p95"}}

``failure`` is ``None`` for a full success, else one of :data:`~buds.evaluation.failures.LABELS`; ``failures``
counts every label (zeros included). ``latency_ms`` summarises the decision latency of every trial (f^r + π^a per
acting step, plus f^k when restabilizing; Monolithic: its policy per step); ``None`` values when nothing ran.
Trial ``i`` uses seed ``EVAL_SEED_BASE + seed_offset + i`` (:mod:`buds.evaluation.seeds`).

Trials are independent jobs of :mod:`buds.parallel`: in this process (``workers=1``), in worker processes that build
the method and environment once, or as Ray tasks (``ray``); every backend gives the result of ``workers=1``.
Anything that goes wrong inside a trial (a refused command, an exception) ends that trial as a recorded failure
(``end_cause`` and ``reason`` in its summary), never the evaluation. A worker process that dies (killed, out of
memory, a lost Ray node) ends the evaluation with an :class:`~buds.errors.EvaluationError` and no result, so no
partial row is counted.
"""

from __future__ import annotations

import functools
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from buds.errors import ConfigError, EvaluationError
from buds.evaluation.failures import LABELS, attribute_failure
from buds.evaluation.methods import Method, check_method, load_method
from buds.evaluation.seeds import eval_seeds
from buds.evaluation.video import RolloutVideo
from buds.parallel import WorkerDiedError, process_state, run_jobs
from buds.provenance import versions
from buds.runtime.direct import run_direct
from buds.runtime.loop import EndCause, EpisodeLog, LoopState, StabilizeActLoop
from buds.runtime.sim_robot import SimRobot
from buds.sim.env import BudsEnv, check_image_size
from buds.sim.task import Task, make_task


@dataclass(frozen=True)
class EvalConfig:
    """One evaluation.

    Attributes:
        task: registered task name.
        method: one of :data:`~buds.evaluation.methods.METHODS`, or ``buds-<N>demo`` (π^a from ``acting_<N>``).
        models: the models folder (``models/<task>/<part>/``); empty for ``oracle``.
        variant: object variant.
        start: start condition passed to the task as ``start=`` (Jacket Zip: clean, occluded); empty: default.
        trials: number of trials (the paper: 10).
        workers: parallel processes (1: in this process).
        ray: a Ray cluster's address (``HOST:PORT`` of a running cluster, :mod:`buds.parallel.ray_tasks`) to
            run the trials as Ray tasks instead (``workers`` is then ignored); empty: no Ray. Every node needs
            ``buds`` and the ``models`` folder at the same path. Needs ``pip install buds[cluster]``.
        seed_offset: added to every evaluation seed.
        max_steps: step budget per trial; 0 = the task's ``max_steps``.
        width, height: camera image size of the environment.
        video: path of an mp4 of the first trial; empty: none.
        video_camera: camera of the video.
        restab_threshold: f^r fires at this probability or above; ``None``: the classifier's own threshold
            (chosen on its validation episodes at training time).
        progress_bar: a bar of finished trials on stderr.
    """

    task: str
    method: str
    models: str = ""
    variant: str = "train"
    start: str = ""
    trials: int = 10
    workers: int = 1
    ray: str = ""
    seed_offset: int = 0
    max_steps: int = 0
    width: int = 160
    height: int = 120
    video: str = ""
    video_camera: str = "side"
    restab_threshold: float | None = None
    progress_bar: bool = True

    def __post_init__(self):
        check_method(self.method)
        for name, lo in (("trials", 1), ("workers", 1), ("seed_offset", 0), ("max_steps", 0), ("width", 32)):
            if getattr(self, name) < lo:
                raise ConfigError(f"EvalConfig.{name}={getattr(self, name)}; allowed: >= {lo}")
        if self.height < 24:
            raise ConfigError(f"EvalConfig.height={self.height}; allowed: >= 24")
        check_image_size(self.width, self.height)  # the renderer's upper limit, before any worker starts
        if self.restab_threshold is not None and not 0.0 < self.restab_threshold <= 1.0:
            raise ConfigError(f"EvalConfig.restab_threshold={self.restab_threshold}; allowed: (0, 1]")

    def make_task(self) -> Task:
        """The task instance (variant and start condition applied).

        Raises:
            UnknownNameError: unknown task, variant or start. ConfigError: the task has no start conditions.
        """
        return make_task(self.task, variant=self.variant, start=self.start or None)


@dataclass
class TrialResult:
    seed: int
    progress: float
    failure: str | None
    steps: int
    restabilizations: int
    latencies_ms: list[float]
    log: EpisodeLog | None = None
    end_cause: str = ""
    reason: str = ""

    def summary(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "progress": self.progress,
            "failure": self.failure,
            "steps": self.steps,
            "restabilizations": self.restabilizations,
            "end_cause": self.end_cause,
            "reason": self.reason,
        }


def run_trial(env: BudsEnv, method: Method, seed: int, max_steps: int = 0, video: RolloutVideo | None = None):
    """Reset ``env`` with ``seed``, run ``method`` for one episode, attribute its failure.

    An exception before the episode's loop runs (reset, building the components) is the trial's failure too."""
    try:
        obs, _ = env.reset(seed=seed)
        robot = SimRobot(env, obs, budget=max_steps or None, observers=[video] if video else None)
        if method.is_direct:
            log = run_direct(robot, method.direct_policy())
        else:
            components = method.components(env, np.random.default_rng(seed))
            loop = StabilizeActLoop(robot, components, method.loop_config)
            if video is not None:
                video.attach(loop)
            log = loop.run()
    except Exception as exc:  # any failure inside a trial is that trial's recorded failure, with its reason
        log = logging.getLogger(__name__)  # the traceback only at DEBUG: the reason is in the trial's result
        log.warning(
            "trial with seed %d raised %s: %s", seed, type(exc).__name__, exc, exc_info=log.isEnabledFor(logging.DEBUG)
        )
        reason = f"{type(exc).__name__}: {exc}"
        log = EpisodeLog(final_state=LoopState.FAILED.value, end_cause=EndCause.EXCEPTION.value, reason=reason)
    states = ("act",) if method.is_direct else ("act", "restabilize")
    return TrialResult(
        seed=seed,
        progress=float(log.progress or 0.0),
        failure=attribute_failure(log),
        steps=log.steps,
        restabilizations=log.restabilizations,
        latencies_ms=log.latencies_ms(states),
        log=log,
        end_cause=log.end_cause,
        reason=log.reason,
    )


class _Worker:
    """The method and environment of one process, built once and reused for every trial it runs."""

    def __init__(self, config: EvalConfig):
        task = config.make_task()
        self.config = config
        self.method = load_method(config.method, config.models, task)
        self.method.restab_threshold = config.restab_threshold
        self.env = BudsEnv(task, cameras=self.method.cameras(), width=config.width, height=config.height)

    def trial(self, seed: int, video: bool = False) -> tuple[TrialResult, bytes | None]:
        """One trial; with ``video``, the mp4 of it as bytes (written where the caller is, not on a Ray node)."""
        if not video:
            result = run_trial(self.env, self.method, seed, self.config.max_steps)
            result.log = None  # not sent across processes
            return result, None
        with tempfile.TemporaryDirectory(prefix="buds-video-") as tmp:
            writer = RolloutVideo(Path(tmp) / "trial.mp4", self.env, self.config.video_camera)
            result = run_trial(self.env, self.method, seed, self.config.max_steps, writer)
            path = writer.close()
            data = path.read_bytes() if path is not None else None
        result.log = None
        return result, data

    def close(self) -> None:
        self.env.close()


def _build_worker(config: EvalConfig) -> _Worker:
    import torch

    # One thread: small per-step models run no faster on more, and OpenMP's spinning threads slow to a crawl when
    # anything else shares the cores (run() restores this process's setting).
    torch.set_num_threads(1)
    return _Worker(config)


def _trial_job(config: EvalConfig, job: tuple[int, bool]) -> tuple[TrialResult, bytes | None]:
    """Job of the engine: ``(seed, video)`` -> the trial's result (and its video)."""
    worker = process_state(("eval", config), functools.partial(_build_worker, config))
    return worker.trial(*job)


def summarize(config: EvalConfig, results: list[TrialResult]) -> dict[str, Any]:
    """The JSON-ready result of an evaluation (see the module docstring)."""
    progress = np.array([r.progress for r in results], dtype=float)
    latencies = np.array([x for r in results for x in r.latencies_ms], dtype=float)
    failures = {label: 0 for label in LABELS}
    for r in results:
        if r.failure is not None:
            failures[r.failure] = failures.get(r.failure, 0) + 1
    lat = (
        {"median": float(np.median(latencies)), "p95": float(np.percentile(latencies, 95))}
        if latencies.size
        else {"median": None, "p95": None}
    )
    return {
        "task": config.task,
        "variant": config.variant,
        "start": config.start or None,
        "method": config.method,
        "mean": float(progress.mean()),
        "std": float(progress.std()),
        "trials": [r.summary() for r in results],
        "failures": failures,
        "latency_ms": lat,
        "versions": versions(),
    }


def run(config: EvalConfig) -> dict[str, Any]:
    """Evaluate ``config.method`` on ``config.task`` over ``config.trials`` seeds; returns the JSON-ready dict.

    Raises:
        UnknownNameError, ConfigError, CheckpointError: bad task, method, settings or models folder.
        EvaluationError: a worker process died before its trial finished (no result).
    """
    import torch

    seeds = eval_seeds(config.trials, config.seed_offset)
    jobs = [(s, bool(config.video) and i == 0) for i, s in enumerate(seeds)]
    threads = torch.get_num_threads()
    try:
        # Fail fast on a bad task, variant or models folder, before the bar, worker processes or Ray tasks start.
        if config.workers > 1 or config.ray:
            load_method(config.method, config.models, config.make_task())
        else:  # this process runs the trials: build its worker now (the first trial reuses it)
            process_state(("eval", config), functools.partial(_build_worker, config))
        # A killed worker is not rerun: the evaluation stops with no result (see the module docstring).
        outcomes = run_jobs(
            functools.partial(_trial_job, config),
            jobs,
            workers=min(config.workers, len(jobs)),
            ray_address=config.ray,
            retries=0,
            desc=f"eval {config.task} {config.method}",
            progress=config.progress_bar,
        )
    except WorkerDiedError as exc:
        raise EvaluationError(
            f"{config.task} / {config.method}: an evaluation worker process died (killed, or out of memory) "
            f"before its trials finished ({exc}); no result was written, rerun the evaluation"
        ) from exc
    finally:
        torch.set_num_threads(threads)
    results = [result for result, _ in outcomes]
    video = outcomes[0][1]
    if config.video and video is not None:
        from buds.data.atomic import atomic_write

        Path(config.video).parent.mkdir(parents=True, exist_ok=True)
        atomic_write(config.video, lambda tmp: tmp.write_bytes(video))
    return summarize(config, results)
