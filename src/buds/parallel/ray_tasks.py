"""The engine's Ray backend: every job one Ray task (one CPU, ``gpus_per_job`` GPUs) on a running cluster.

``buds`` only connects to a cluster; it never starts a Ray head (``ray.init`` is always given an address, so it
cannot fall back to starting one). The cluster is started by its owner with ``ray start --head --node-ip-address
<private ip>`` (and ``ray start --address <head>:6379`` on each other node), on a private network: Ray's
dashboard and job API had no authentication (CVE-2023-48022, exploited in the wild), and Ray's servers listen on
every interface of a node whatever ``--node-ip-address`` says (Ray 2.61 turns 127.0.0.1 into the node's own
address). Ray 2.61 refuses clients without the cluster's token (``ray get-auth-token``) unless started with
``RAY_AUTH_MODE=disabled``; see ``docs/cluster.md``.

What the workers need from this process travels with the job: the job function and its arguments (pickled), and
the environment variables in :data:`FORWARDED_ENV` (a task module outside ``buds``, the renderer). Every node must
have ``buds`` (the same version) installed, and whatever files the jobs read (an evaluation's models folder) at the
same path; results come back to this process, which alone writes the output files.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from buds.errors import ConfigError
from buds.parallel.engine import died

FORWARDED_ENV = ("BUDS_TASK_MODULES", "MUJOCO_GL", "PYOPENGL_PLATFORM")
INSTALL_HINT = "pip install 'buds[cluster]' (in a clone: pip install -e '.[cluster]')"


def import_ray():
    """The ``ray`` module. Raises ConfigError naming the extra when Ray is not installed."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(f"--ray needs Ray, which is not installed here: {INSTALL_HINT}") from exc
    return ray


def connect(address: str):
    """Connect this process to the running Ray cluster at ``address`` (once; later calls reuse the connection).

    Raises:
        ConfigError: Ray is not installed, or no cluster answers at ``address``.
    """
    ray = import_ray()
    if ray.is_initialized():
        return ray
    env = {name: os.environ[name] for name in FORWARDED_ENV if name in os.environ}
    options: dict[str, Any] = {"logging_level": logging.WARNING}
    if env:
        options["runtime_env"] = {"env_vars": env}
    if address == "local":  # ray.init's word for "start a new instance here": buds never does that
        raise ConfigError("--ray local: buds connects to a running Ray cluster only; pass its HOST:PORT (or auto)")
    try:
        ray.init(address=address, **options)
    except (ConnectionError, TimeoutError, ValueError, RuntimeError, ray.exceptions.RayError) as exc:
        raise ConfigError(
            f"--ray {address}: cannot connect to a Ray cluster there ({type(exc).__name__}: {exc}); start one with "
            "`ray start --head --node-ip-address <private ip>` (docs/cluster.md) and pass its HOST:PORT"
        ) from exc
    return ray


def _call(fn: Callable[[Any], Any], job: Any) -> Any:
    return fn(job)


def imap_ray(
    fn: Callable[[Any], Any],
    jobs: Iterable[Any],
    address: str,
    *,
    retries: int,
    gpus_per_job: float,
    lookahead: int | None,
) -> Iterator[tuple[int, Any]]:
    """The jobs as Ray tasks; ``(index, result)`` in job order (see ``imap_jobs``). Connects before returning."""
    ray = connect(address)
    task = ray.remote(_call).options(
        num_cpus=1, num_gpus=gpus_per_job, max_retries=retries, retry_exceptions=False, name="buds-job"
    )
    if lookahead is None:
        lookahead = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
    return _results(ray, task, ray.put(fn), jobs, retries, lookahead)


def _results(ray, task, fn_ref, jobs, retries: int, lookahead: int) -> Iterator[tuple[int, Any]]:
    from ray.exceptions import RayError, RayTaskError

    source = enumerate(jobs)
    running: dict[Any, int] = {}  # ObjectRef -> job index
    outcomes: dict[int, tuple[str, Any]] = {}
    next_index, drawn, exhausted = 0, 0, False
    try:
        while True:
            while not exhausted and drawn < next_index + lookahead:
                try:
                    index, job = next(source)
                except StopIteration:
                    exhausted = True
                    break
                running[task.remote(fn_ref, job)] = index
                drawn += 1
            if not running and next_index not in outcomes:
                return
            if running and next_index not in outcomes:
                ready, _ = ray.wait(list(running), num_returns=1)
                for ref in ready:
                    index = running.pop(ref)
                    try:
                        outcomes[index] = ("ok", ray.get(ref))
                    except RayTaskError as exc:  # the job raised: its own exception, at its turn
                        outcomes[index] = ("error", exc)
                    except RayError as exc:  # the worker or its node died more often than Ray reran the task
                        cause = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
                        outcomes[index] = ("died", died(index, retries + 1, retries, cause))
            while next_index in outcomes:
                kind, value = outcomes.pop(next_index)
                if kind == "died":
                    raise value
                if kind == "error":
                    cause = getattr(value, "cause", None)
                    if isinstance(cause, Exception):
                        raise cause from value
                    raise value
                yield next_index, value
                next_index += 1
    finally:
        for ref in running:  # jobs past the point the caller stopped at, or after an error
            try:
                ray.cancel(ref)
            except Exception:  # a task that finished or whose node is gone meanwhile: nothing to stop
                pass
