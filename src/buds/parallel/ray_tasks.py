"""The engine's Ray backend: every job one Ray task (one CPU, ``gpus_per_job`` GPUs) on a running cluster.

``buds`` connects to a cluster; it never starts one at an address. The cluster is started by its owner with
``ray start --head --node-ip-address <private ip>`` (and ``ray start --address <head>:6379`` on each other node),
on a private network: Ray's dashboard and job API have no authentication (CVE-2023-48022). The one exception,
``local``, starts a Ray instance of this machine for this process only, bound to 127.0.0.1 and without the dashboard.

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
LOCAL = "local"
INSTALL_HINT = "pip install 'buds[cluster]' (in a clone: pip install -e '.[cluster]')"


def import_ray():
    """The ``ray`` module. Raises ConfigError naming the extra when Ray is not installed."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError(f"--ray needs Ray, which is not installed here: {INSTALL_HINT}") from exc
    return ray


def connect(address: str):
    """Connect this process to the Ray cluster at ``address`` (once; later calls reuse the connection).

    ``local`` starts a Ray instance of this machine, bound to 127.0.0.1, that ends with this process.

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
    try:
        if address == LOCAL:
            ray.init(address=LOCAL, include_dashboard=False, _node_ip_address="127.0.0.1", **options)
        else:
            ray.init(address=address, **options)
    except (ConnectionError, TimeoutError, ValueError, RuntimeError, ray.exceptions.RayError) as exc:
        raise ConfigError(
            f"--ray {address}: cannot connect to a Ray cluster there ({type(exc).__name__}: {exc}); start one with "
            "`ray start --head --node-ip-address <private ip>` and pass its HOST:PORT, or use --ray local"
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
