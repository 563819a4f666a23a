"""The job engine's interface: run ``fn(job)`` for many independent jobs and get the results in job order.

Three backends behind one call, chosen by the arguments:

| arguments | backend | a worker that dies |
|---|---|---|
| ``workers=1`` | this process, one job after the other | (this process dies with it) |
| ``workers=N`` | N spawned processes (:mod:`buds.parallel.local`) | its job is rerun in a new process, up to ``retries`` times |
| ``ray_address=ADDRESS`` | Ray tasks of one CPU (and ``gpus_per_job`` GPUs) on a running cluster | Ray reruns the task, up to ``retries`` times |

A job's exception is raised in the caller, at the job's turn in the order (so a job past the point where the caller
stops reading never fails the run); a job whose worker died more than ``retries`` times raises
:class:`WorkerDiedError` at its turn. Nothing of Ray is imported unless ``ray_address`` is given.

``fn`` and every job are pickled (by reference for module-level functions: ``functools.partial(f, config)`` with a
module-level ``f`` is the usual form); a job function that needs a costly object (an environment, loaded models)
builds it once per worker with :func:`buds.parallel.state.process_state`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from buds.errors import BudsError, ConfigError


class WorkerDiedError(BudsError):
    """A job's worker process died (killed, out of memory, a lost node) more often than the engine reruns it."""


def imap_jobs(
    fn: Callable[[Any], Any],
    jobs: Iterable[Any],
    *,
    workers: int = 1,
    ray_address: str = "",
    retries: int = 2,
    gpus_per_job: float = 0.0,
    lookahead: int | None = None,
) -> Iterator[tuple[int, Any]]:
    """Run ``fn(job)`` for every job; yield ``(index, result)`` in job order as soon as the next one is done.

    Args:
        fn: a picklable function of one job.
        jobs: any iterable, also a lazy or endless one: it is drawn at most ``lookahead`` jobs ahead of the last
            result yielded, so a caller that stops early (``break``) has run only a few jobs more than it used.
            The jobs still running when the iterator is closed are stopped.
        workers: processes on this machine (1: this process); ignored with ``ray_address``.
        ray_address: a running Ray cluster (``HOST:PORT``; ``auto``: the one started on this machine), which is
            connected to, never started; empty: no Ray.
        retries: reruns of a job whose worker died (0: the first death raises :class:`WorkerDiedError`).
        gpus_per_job: GPUs Ray reserves for each job (training); the local backends ignore it.
        lookahead: jobs started ahead of the next result (default: twice the parallel workers).

    Raises:
        ConfigError: ``workers`` < 1, ``retries`` < 0, ``gpus_per_job`` < 0 or ``lookahead`` < 1.
        ConfigError: Ray is asked for but not installed (``pip install buds[cluster]``), or its cluster cannot
            be reached.
        WorkerDiedError: (while iterating) a job's worker died more than ``retries`` times.
        Exception: (while iterating) whatever a job raised.
    """
    if workers < 1:
        raise ConfigError(f"workers={workers}; allowed: >= 1")
    if retries < 0:
        raise ConfigError(f"retries={retries}; allowed: >= 0")
    if gpus_per_job < 0:
        raise ConfigError(f"gpus_per_job={gpus_per_job}; allowed: >= 0")
    if lookahead is not None and lookahead < 1:
        raise ConfigError(f"lookahead={lookahead}; allowed: >= 1")
    if ray_address:
        from buds.parallel.ray_tasks import imap_ray

        return imap_ray(fn, jobs, ray_address, retries=retries, gpus_per_job=gpus_per_job, lookahead=lookahead)
    from buds.parallel.local import imap_in_process, imap_pool

    if workers == 1:
        return imap_in_process(fn, jobs)
    return imap_pool(fn, jobs, workers, retries=retries, lookahead=lookahead or 2 * workers)


def run_jobs(
    fn: Callable[[Any], Any],
    jobs: Iterable[Any],
    *,
    workers: int = 1,
    ray_address: str = "",
    desc: str = "",
    progress: bool = False,
    retries: int = 2,
    gpus_per_job: float = 0.0,
) -> list[Any]:
    """Run ``fn(job)`` for every job (see :func:`imap_jobs`); returns the results in job order.

    ``progress`` shows a bar of finished jobs, labelled ``desc``.
    """
    from tqdm import tqdm

    jobs = list(jobs)
    results: list[Any] = []
    results_iter = imap_jobs(
        fn, jobs, workers=workers, ray_address=ray_address, retries=retries, gpus_per_job=gpus_per_job
    )
    with tqdm(total=len(jobs), desc=desc or None, unit="job", disable=not progress) as bar:
        for _, result in results_iter:
            results.append(result)
            bar.update(1)
    return results


def died(index: int, deaths: int, retries: int, cause: str = "") -> WorkerDiedError:
    """The error of job ``index`` whose worker died ``deaths`` times (``retries`` reruns allowed)."""
    detail = f" ({cause})" if cause else ""
    rerun = f", rerun {retries} time(s)" if retries else ", not rerun (retries=0)"
    return WorkerDiedError(
        f"job {index}: its worker process died (killed, or out of memory){detail}{rerun}; no result for it"
    )
