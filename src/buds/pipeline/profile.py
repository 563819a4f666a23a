"""Where the time goes inside each stage: ``buds reproduce --profile``.

After the run, cProfile runs on a small piece of each stage kind, in this process:

- collection: one episode of each dataset kind the task collects (into a temporary folder);
- training: :data:`TRAIN_STEPS` optimizer steps of each model, on the run's datasets (the loop's batch iterator
  is cut short; the epoch's validation pass and checkpoint still run), with the pipeline's torch threads;
- evaluation: one trial of each method, with the run's models (no video).

Each function's own time goes to a category (:data:`CATEGORIES`: MuJoCo physics, rendering, IK, model forward
and backward, the optimizer, data loading, HDF5, video); a function in none inherits its callers' categories in
proportion to the time they call it for, so the categories add up to the profiled time, and time inside a
category's function counts for the innermost category (HDF5 reads inside a dataset's loading count as HDF5).
cProfile slows Python calls more than the C work below them (MuJoCo, torch kernels), so the shares are
what to read, not the seconds.
"""

from __future__ import annotations

import contextlib
import cProfile
import dataclasses
import pstats
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from buds.pipeline.reproduce import ReproduceConfig

TRAIN_STEPS = 5
OTHER = "other"


def _builtin(name: str, *parts: str) -> bool:
    return name.startswith("<") and any(p in name for p in parts)


# (category, test of (file, function name)), in the order tried.
CATEGORIES: tuple[tuple[str, Callable[[str, str], bool]], ...] = (
    ("physics", lambda f, n: _builtin(n, "mujoco._functions.mj_")),
    (
        "rendering",
        lambda f, n: (
            _builtin(n, "mujoco._render.")
            or f.endswith(("buds/sim/renderer.py", "mujoco/renderer.py"))
            or "/OpenGL/" in f
            or "/mujoco/egl/" in f
        ),
    ),
    ("IK", lambda f, n: f.endswith("buds/sim/ik.py")),
    ("model forward", lambda f, n: f.endswith("torch/nn/modules/module.py") and n == "_call_impl"),
    (
        "model backward",
        lambda f, n: (
            ("torch/autograd/" in f and n == "backward")
            or (f.endswith("torch/_tensor.py") and n == "backward")
            or _builtin(n, "run_backward")
        ),
    ),
    ("optimizer", lambda f, n: "/torch/optim/" in f),
    ("augmentation", lambda f, n: f.endswith("buds/training/augment.py")),
    (
        "data loading",
        lambda f, n: (
            "/torch/utils/data/" in f
            or f.endswith(("buds/training/datasets.py", "buds/training/policy_data.py"))
            or "/buds/data/" in f
        ),
    ),
    ("HDF5", lambda f, n: "/h5py/" in f or _builtin(n, "h5py")),
    ("video", lambda f, n: "/imageio" in f or "/av/" in f),
)
CATEGORY_NAMES = tuple(c for c, _ in CATEGORIES) + (OTHER,)


def category_of(file: str, name: str) -> str | None:
    """The category of a function (``file`` as cProfile names it, ``~`` for a builtin), or None."""
    file = file.replace("\\", "/")
    for category, test in CATEGORIES:
        if test(file, name):
            return category
    return None


def attribute(stats: dict) -> dict[str, float]:
    """Seconds per category from ``pstats.Stats(...).stats`` (see the module docstring); the values sum to the
    profiled time."""
    share: dict = {}
    order = sorted(stats, key=lambda f: -stats[f][3])  # callers tend to come before their callees
    for f in order:
        c = category_of(f[0], f[2])
        share[f] = {c or OTHER: 1.0}
    fixed = {f for f in order if category_of(f[0], f[2])}
    for _ in range(30):  # propagate the callers' shares to the functions of no category, until it settles
        changed = 0.0
        for f in order:
            callers = stats[f][4]
            if f in fixed or not callers:
                continue
            weights = {g: (v[3] or v[1]) for g, v in callers.items() if g in share and g != f}
            total = sum(weights.values())
            if total <= 0:
                continue
            new: dict[str, float] = {}
            for g, w in weights.items():
                for c, s in share[g].items():
                    new[c] = new.get(c, 0.0) + s * w / total
            changed = max(changed, *(abs(new.get(c, 0) - share[f].get(c, 0)) for c in set(new) | set(share[f])))
            share[f] = new
        if changed < 1e-6:
            break
    seconds = dict.fromkeys(CATEGORY_NAMES, 0.0)
    for f, (_, _, tt, _, _) in stats.items():
        for c, s in share[f].items():
            seconds[c] += tt * s
    return seconds


def profiled(fn: Callable[[], object]) -> dict:
    """Run ``fn`` under cProfile; ``{"wall_s", "categories": {name: s}}``."""
    profile = cProfile.Profile()
    t0 = time.perf_counter()
    profile.enable()
    try:
        fn()
    finally:
        profile.disable()
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "categories": attribute(pstats.Stats(profile).stats)}


@contextlib.contextmanager
def _steps_cut_to(n: int):
    """The training loop's batch iterator (its tqdm) stops after ``n`` batches."""
    from buds.training import loop

    bar = loop.tqdm

    class Cut:
        def __init__(self, iterable, *args, **kwargs):
            self.inner = bar(iterable, *args, **kwargs)

        def __iter__(self):
            for i, batch in enumerate(self.inner):
                if i >= n:
                    break
                yield batch

        def set_postfix(self, *args, **kwargs):
            self.inner.set_postfix(*args, **kwargs)

    loop.tqdm = Cut
    try:
        yield
    finally:
        loop.tqdm = bar


def _collect_units(config: ReproduceConfig, task: str, tmp: Path) -> dict[str, dict]:
    from buds.collection import CollectConfig
    from buds.collection import run as collect
    from buds.pipeline.items import collect_items
    from buds.pipeline.plan import ACTOR_ROLLOUTS, UNION_KIND

    units = {}
    for item in collect_items(config, task):
        if item.kind in ("subset", UNION_KIND) or item.name == ACTOR_ROLLOUTS:  # copies; a restab rollout as restab's
            continue
        fields = {f.name for f in dataclasses.fields(CollectConfig)}
        kwargs = dict(task=task, kind=item.kind, out=tmp / f"{item.name}.hdf5", n=1, width=config.width,
                      height=config.height, progress_bar=False)  # fmt: skip
        if "workers" in fields:
            kwargs["workers"] = 1  # in this process, where the profiler sees it
        unit = profiled(lambda kw=kwargs: collect(CollectConfig(**kw)))
        units[item.key] = {**unit, "what": "1 episode"}
    return units


def _train_units(config: ReproduceConfig, task: str, tmp: Path) -> dict[str, dict]:
    import torch

    from buds.pipeline.items import train_items
    from buds.pipeline.reproduce import train_job_for
    from buds.training import preset_config
    from buds.training import run as train

    units = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(config.train_threads or threads)
    try:
        for item in train_items(config, task):
            job = train_job_for(config, item)
            overrides = {**job.overrides, "out": str(tmp / item.name), "epochs": 1, "progress": False}
            train_config = preset_config(job.kind, job.preset, **overrides)
            with _steps_cut_to(TRAIN_STEPS), contextlib.redirect_stdout(None):
                unit = profiled(lambda c=train_config: train(c))
            units[item.key] = {**unit, "what": f"{TRAIN_STEPS} steps + validation"}
    finally:
        torch.set_num_threads(threads)
    return units


def _eval_units(config: ReproduceConfig, task: str) -> dict[str, dict]:
    import torch

    from buds.evaluation.evaluate import EvalConfig
    from buds.evaluation.evaluate import run as evaluate
    from buds.pipeline.items import eval_items

    units, seen = {}, set()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as evaluation runs
    try:
        for item in eval_items(config, task):
            if item.kind in seen:
                continue
            seen.add(item.kind)
            row = item.row
            ev = EvalConfig(task=task, method=row.method, models=str(config.out / "models"), variant=row.variant,
                            start=row.start, trials=1, workers=1, width=config.width, height=config.height,
                            progress_bar=False)  # fmt: skip
            units[item.key] = {**profiled(lambda e=ev: evaluate(e)), "what": "1 trial"}
    finally:
        torch.set_num_threads(threads)
    return units


def profile_run(config: ReproduceConfig) -> dict:
    """The ``profile`` object of ``results.json``: ``{"units": {item key: {"what", "wall_s", "categories"}},
    "stages": {stage: {category: s}}}``; needs the run's datasets and models in ``config.out``."""
    units: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="buds-profile-") as tmp:
        for task in config.task_list:
            units |= _collect_units(config, task, Path(tmp) / "data" / task)
            units |= _train_units(config, task, Path(tmp) / "models" / task)
            units |= _eval_units(config, task)
    stages: dict[str, dict[str, float]] = {}
    for key, unit in units.items():
        stage = stages.setdefault(key.split("/")[0], dict.fromkeys(CATEGORY_NAMES, 0.0))
        for c, s in unit["categories"].items():
            stage[c] += s
    return {"units": units, "stages": stages}
