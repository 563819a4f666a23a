"""``buds reproduce``: collect every dataset, train every model, evaluate every method, write the report.

Layout of the output folder::

    DIR/data/<task>/<dataset>.hdf5      (+ .done when complete)
    DIR/models/<task>/<model>/          (buds train run folders; metrics.json when complete)
    DIR/eval/<row>.json                 (one buds eval object per row)
    DIR/videos/<task>__<method>.mp4
    DIR/report.md, DIR/results.json, DIR/success.png

A rerun reuses every finished stage: a dataset with its ``.done`` marker, a model with its ``metrics.json``, an
evaluation with its JSON. An unfinished dataset is recollected from scratch.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from buds.data.atomic import atomic_write_text
from buds.data.lock import WriterLock
from buds.errors import ConfigError, UnknownNameError
from buds.pipeline.plan import DEFAULT_TASK, Row, benchmark_tasks, datasets_for, models_for, rows_for
from buds.pipeline.subset import write_first_episodes
from buds.provenance import versions

PRESETS = ("quick", "paper", "tiny")


@dataclass(frozen=True)
class ReproduceConfig:
    """Args of :func:`run`.

    Attributes:
        tasks: tasks to run (``("all",)`` or names).
        preset: ``quick`` (this CPU), ``paper`` (the paper's hyperparameters) or ``tiny`` (a smoke test: few
            demonstrations, few training steps, two trials).
        out: output folder.
        trials: evaluation trials per row (default 10, as the paper; tiny: 2).
        workers: parallel evaluation processes.
        width, height: camera image size.
        videos: write one rollout video per method and task.
        only_methods: evaluate only the rows of these methods, and collect and train only what they load
            (empty: every row, every model).
    """

    tasks: tuple[str, ...] = (DEFAULT_TASK,)
    preset: str = "quick"
    out: Path = Path("runs/reproduce")
    trials: int | None = None
    workers: int = 2
    width: int = 160
    height: int = 120
    videos: bool = True
    only_methods: tuple[str, ...] = ()
    progress: bool = True
    overrides: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise UnknownNameError("preset", self.preset, PRESETS)
        for t in self.task_list:
            if t not in benchmark_tasks():
                raise UnknownNameError("task", t, (*benchmark_tasks(), "all"))
        if self.workers < 1:
            raise ConfigError(f"ReproduceConfig.workers={self.workers} must be ≥ 1")
        if self.trials is not None and self.trials < 1:
            raise ConfigError(f"ReproduceConfig.trials={self.trials} must be ≥ 1 (None: the preset's)")
        from buds.evaluation.methods import METHODS

        for m in self.only_methods:
            if m not in METHODS:
                raise UnknownNameError("method", m, METHODS)

    @property
    def task_list(self) -> tuple[str, ...]:
        return benchmark_tasks() if "all" in self.tasks else tuple(self.tasks)

    @property
    def n_trials(self) -> int:
        return self.trials or (2 if self.preset == "tiny" else 10)


def _scale(config: ReproduceConfig, n: int) -> int:
    """Dataset sizes: the paper's, or 3 items in the tiny smoke test (acting_40: 4)."""
    return n if config.preset != "tiny" else max(2, n // 10)


def _log(config: ReproduceConfig, message: str) -> None:
    if config.progress:
        print(f"[reproduce] {message}", flush=True)


def collect_stage(config: ReproduceConfig, task: str) -> dict[str, Path]:
    """Every dataset of ``task``; returns name -> file."""
    from buds.collection import CollectConfig
    from buds.collection import run as collect

    folder = config.out / "data" / task
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for name, (kind, n) in datasets_for(task, config.only_methods).items():
        path, done = folder / f"{name}.hdf5", folder / f"{name}.done"
        files[name] = path
        if done.exists():
            continue
        path.unlink(missing_ok=True)
        _log(config, f"{task}: collecting {name} ({_scale(config, n)} items)")
        t0 = time.perf_counter()
        summary = collect(
            CollectConfig(
                task=task,
                kind=kind,
                out=path,
                n=_scale(config, n),
                width=config.width,
                height=config.height,
                progress_bar=config.progress,
            )
        )
        summary["wall_s"] = time.perf_counter() - t0
        atomic_write_text(done, json.dumps(summary))
    if "acting_40" not in files:  # no chosen method acts with a learned policy
        return files
    acting, done = folder / "acting.hdf5", folder / "acting.done"
    files["acting"] = acting
    if not done.exists():
        acting.unlink(missing_ok=True)
        n = write_first_episodes(files["acting_40"], acting, _scale(config, 20))
        atomic_write_text(done, json.dumps({"items": n, "from": "acting_40"}))
    return files


def train_stage(config: ReproduceConfig, task: str, files: dict[str, Path]) -> dict[str, Path]:
    """Every model of ``task``; returns name -> run folder."""
    from buds.training import preset_config
    from buds.training import run as train

    folder = config.out / "models" / task
    out = {}
    for name, (kind, dataset) in models_for(task, config.only_methods).items():
        run_dir = folder / name
        out[name] = run_dir
        if (run_dir / "metrics.json").exists():
            continue
        _log(config, f"{task}: training {name} ({kind}, preset {config.preset})")
        preset = "quick" if config.preset == "tiny" else config.preset
        overrides = dict(config.overrides.get(kind, {}))
        if config.preset == "tiny":
            overrides = {
                "epochs": 1,
                **({"steps_per_epoch": 2} if kind in ("acting", "bc-stabilizer", "monolithic") else {}),
                **({"augment_factor": 1} if kind in ("keypoint", "grasp", "restab") else {}),
                **overrides,
            }
        t0 = time.perf_counter()
        train(
            preset_config(
                kind, preset, data=str(files[dataset]), out=str(run_dir), progress=config.progress, **overrides
            )
        )
        (run_dir / "wall_s.json").write_text(json.dumps({"wall_s": time.perf_counter() - t0}))
    return out


def eval_stage(config: ReproduceConfig, task: str) -> list[dict]:
    """Every evaluation row of ``task``; returns the eval objects."""
    from buds.evaluation.evaluate import EvalConfig
    from buds.evaluation.evaluate import run as evaluate

    folder = config.out / "eval"
    folder.mkdir(parents=True, exist_ok=True)
    videos = config.out / "videos"
    videos.mkdir(parents=True, exist_ok=True)
    results = []
    seen_video: set[str] = set()
    for row in rows_for(task):
        if config.only_methods and row.method not in config.only_methods:
            continue
        path = folder / f"{row.key}.json"
        if path.exists():
            results.append(json.loads(path.read_text()))
            continue
        video = ""
        if config.videos and row.method not in seen_video and row.variant == "train":
            video = str(videos / f"{task}__{row.method}.mp4")
            seen_video.add(row.method)
        _log(
            config,
            f"{task}: evaluating {row.method} ({row.variant}{', ' + row.start if row.start else ''}), "
            f"{config.n_trials} trials",
        )
        t0 = time.perf_counter()
        result = evaluate(
            EvalConfig(
                task=task,
                method=row.method,
                models=str(config.out / "models"),
                variant=row.variant,
                start=row.start,
                trials=config.n_trials,
                workers=config.workers,
                width=config.width,
                height=config.height,
                video=video,
            )
        )
        result["wall_s"] = time.perf_counter() - t0
        atomic_write_text(path, json.dumps(result))
        results.append(result)
    return results


def run(config: ReproduceConfig) -> dict:
    """The whole pipeline; returns the ``results.json`` object.

    Raises:
        LockError: another ``buds reproduce`` writes into ``config.out``.
    """
    t0 = time.perf_counter()
    if config.out.exists() and not config.out.is_dir():
        raise ConfigError(f"--out {config.out} is an existing file, not a folder; choose another path")
    config.out.mkdir(parents=True, exist_ok=True)
    with WriterLock(config.out):  # one reproduce per output folder
        return _run_locked(config, t0)


def _run_locked(config: ReproduceConfig, t0: float) -> dict:
    from buds.pipeline.report import write_report

    rows = []
    for task in config.task_list:
        files = collect_stage(config, task)
        train_stage(config, task, files)
        rows += eval_stage(config, task)
    results = {
        "preset": config.preset,
        "tasks": list(config.task_list),
        "wall_s": time.perf_counter() - t0,
        "versions": versions(),
        "rows": rows,
    }
    atomic_write_text(config.out / "results.json", json.dumps(results, indent=1))
    write_report(config.out, results)
    _log(config, f"done in {results['wall_s'] / 60:.1f} min: {config.out / 'report.md'}")
    return results


__all__ = ["ReproduceConfig", "Row", "run"]
