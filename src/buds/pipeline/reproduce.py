"""``buds reproduce``: collect every dataset, train every model, evaluate every method, write the report.

Layout of the output folder::

    DIR/data/<task>/<dataset>.hdf5      (+ .done when complete)
    DIR/models/<task>/<model>/          (buds train run folders; metrics.json when complete)
    DIR/eval/<row>.json                 (one buds eval object per row)
    DIR/videos/<task>__<method>.mp4
    DIR/report.md, DIR/results.json, DIR/success.png (+ DIR/demos.png with ``demos``)

A rerun reuses every finished stage: a dataset with its ``.done`` marker, a model with its ``metrics.json``, an
evaluation with its JSON, unless what it was made from changed since (an evaluation: a model it loads or the trial
count; f^r's rollouts of π^a: that π^a; f^r and the set it trains on: their datasets): then the old one moves to a
``stale/`` folder beside it and is made again. An unfinished dataset is continued from its next seed (``buds collect --resume``).

With ``acting_seeds`` K > 1, π^a trains once per seed (``models/<task>/acting_seed<k>/``) and ``acting`` is a
copy of the candidate BUDS does best with on the selection seeds, with ``selection.json``
(:mod:`buds.evaluation.select`), as robomimic selects by rollouts.

Each stage item (a dataset, a model, an evaluation row; :mod:`buds.pipeline.items`) records its wall and CPU
seconds (child processes included) where it marks itself finished, and ``results.json`` gathers them with the
totals per task and stage under ``"stages"``. A task's trainings run ``jobs`` at a time in spawned processes
(:mod:`buds.pipeline.train_jobs`). ``--profile`` adds where the time goes inside each stage kind
(:mod:`buds.pipeline.profile`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from buds.data.atomic import atomic_write_text
from buds.data.lock import WriterLock
from buds.errors import ConfigError, UnknownNameError
from buds.pipeline.clock import Clock
from buds.pipeline.estimate import estimate_items
from buds.pipeline.items import (
    STAGES,
    StageItem,
    collect_items,
    dataset_size,
    done_file,
    eval_items,
    inputs_file,
    is_done,
    item_inputs,
    set_aside,
    stage_items,
    train_items,
)
from buds.pipeline.plan import (
    ACTOR_ROLLOUTS,
    DATASETS,
    DEFAULT_TASK,
    MAX_ACTING_SEEDS,
    MIXED,
    SELECT_KIND,
    UNION_KIND,
    UNION_PARTS,
    Row,
    benchmark_tasks,
    candidate_seed,
    check_demos,
    mixed_epochs,
    models_for,
)
from buds.pipeline.progress import PipelineProgress
from buds.pipeline.subset import write_first_episodes
from buds.pipeline.times import item_record
from buds.pipeline.train_jobs import TrainJob, run_train_jobs
from buds.provenance import versions
from buds.training.config import DEFAULT_POLICY, PRESET_VALUES, task_overrides

PRESETS = ("quick", "paper", "tiny")
DEVICES = ("cpu", "cuda")


@dataclass(frozen=True)
class ReproduceConfig:
    """Args of :func:`run`.

    Attributes:
        tasks: tasks to run (``("all",)`` or names).
        preset: ``quick`` (this CPU), ``paper`` (the paper's hyperparameters) or ``tiny`` (a smoke test: few
            demonstrations, few training steps, two trials).
        out: output folder.
        trials: evaluation trials per row (default 10, as the paper; tiny: 2).
        workers: parallel collection and evaluation processes.
        width, height: camera image size.
        videos: write one rollout video per method and task.
        only_methods: evaluate only the rows of these methods, and collect and train only what they load
            (empty: every row, every model).
        progress: print the pipeline's progress lines and the inner stages' bars.
        jobs: trainings of a task run side by side, each in its own process (1: one after another in this
            process). Default 1: on this project's shared 2-core machine two side by side were slower than one
            after the other (docs/pipeline.md); ``--jobs 2`` is for cores that are otherwise idle.
        train_threads: torch threads of each training (0: torch's default, the cores; the old path). Default 1:
            on the shared 2-core machine a training on 2 threads took 2.3 times as long as on 1. The count
            changes a model's rounding, so models are bitwise the same for every ``jobs`` at the same
            ``train_threads``.
        device: where models train (``cuda``: a GPU).
        profile: after the run, profile a piece of each stage kind (``results.json``'s ``"profile"``).
        ray: a Ray cluster address (``buds.parallel``): collection episodes, evaluation trials and trainings
            run as its tasks; empty: this machine only, and nothing of Ray is imported.
        demos: the data-efficiency curve: for each N (1 to 40, stored sorted), π^a trained on the first N demos
            of acting_40 (``acting_<N>``; 20 and 40 are the ``acting`` and ``acting_40`` models) and a BUDS row
            with it on the training objects (``buds-<N>demo``; 20 is the ``buds`` row), reported as success
            against N. Empty: no curve.
        acting_seeds: K > 1: train π^a with K seeds (0 .. K-1) and keep the one BUDS does best with on the
            selection seeds 101000+ (never the report's); 1: one π^a, seed 0, as before.
        selection_trials: BUDS trials per candidate of that selection (None: 20; tiny: 2).
        restab_actor_rollouts: rollouts of the trained (and selected) π^a added to f^r's scripted ones, f^r then
            training after π^a (:attr:`buds.taskspec.TaskSpec.restab_actor_rollouts`; π^a's selection then runs
            BUDS with the oracle f^r). None: each task's own (Cut Vegetable 20, the others 0); 0: the scripted
            rollouts only, as the paper.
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
    jobs: int = 1
    train_threads: int = 1
    device: str = "cpu"
    profile: bool = False
    ray: str = ""
    demos: tuple[int, ...] = ()
    acting_seeds: int = 1
    selection_trials: int | None = None
    restab_actor_rollouts: int | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESETS:
            raise UnknownNameError("preset", self.preset, PRESETS)
        for t in self.task_list:
            if t not in benchmark_tasks():
                raise UnknownNameError("task", t, (*benchmark_tasks(), "all"))
        if self.workers < 1:
            raise ConfigError(f"ReproduceConfig.workers={self.workers} must be ≥ 1")
        if self.jobs < 1:
            raise ConfigError(f"ReproduceConfig.jobs={self.jobs} must be ≥ 1")
        if self.train_threads < 0:
            raise ConfigError(f"ReproduceConfig.train_threads={self.train_threads} must be ≥ 0 (0: torch's default)")
        if self.device.split(":")[0] not in DEVICES:
            raise ConfigError(f"ReproduceConfig.device={self.device!r}; allowed: cpu, cuda, cuda:N")
        if not 1 <= self.acting_seeds <= MAX_ACTING_SEEDS:
            raise ConfigError(
                f"ReproduceConfig.acting_seeds={self.acting_seeds} must be from 1 (one π^a) to {MAX_ACTING_SEEDS}"
            )
        if self.selection_trials is not None and self.selection_trials < 1:
            raise ConfigError(f"ReproduceConfig.selection_trials={self.selection_trials} must be ≥ 1")
        if self.restab_actor_rollouts is not None and self.restab_actor_rollouts < 0:
            raise ConfigError(
                f"ReproduceConfig.restab_actor_rollouts={self.restab_actor_rollouts} must be ≥ 0 (0: f^r on the "
                f"scripted rollouts only, as the paper; None: each task's own)"
            )
        if self.trials is not None and self.trials < 1:
            raise ConfigError(f"ReproduceConfig.trials={self.trials} must be ≥ 1 (None: the preset's)")
        object.__setattr__(self, "demos", check_demos(tuple(self.demos)))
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

    @property
    def n_selection_trials(self) -> int:
        return self.selection_trials or (2 if self.preset == "tiny" else 20)


def _engine_fields(cls, config: ReproduceConfig) -> dict:
    """``workers`` and ``ray`` (the job engine of :mod:`buds.parallel`) for a stage config that has them."""
    from dataclasses import fields

    names = {f.name for f in fields(cls)}
    if config.ray and "ray" not in names:
        raise ConfigError(f"--ray: {cls.__name__} has no Ray backend in this version of buds")
    engine = {}
    if "workers" in names:
        engine["workers"] = config.workers
    if config.ray:
        engine["ray"] = config.ray
    return engine


def collect_stage(
    config: ReproduceConfig, task: str, progress: PipelineProgress | None = None, after_acting: bool = False
) -> dict[str, Path]:
    """Every dataset of ``task`` that needs no trained π^a, or (``after_acting``) those that do: f^r's rollouts
    of π^a (``models/<task>/acting`` acts beside the oracle stabilizer, on the restab seeds after the scripted
    set's) and the set joining them to the scripted ones; returns name -> file."""
    from buds.collection import CollectConfig
    from buds.collection import run as collect
    from buds.data.restab import write_restab_union
    from buds.seeds import COLLECT_SEED_BASE

    progress = progress or PipelineProgress([], {}, enabled=False)
    folder = config.out / "data" / task
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    for item in collect_items(config, task, after_acting):
        path, done = folder / f"{item.name}.hdf5", done_file(config.out, item)
        files[item.name] = path
        if is_done(config.out, item):
            progress.reuse(item)
            continue
        if done.exists() or _begun_by_another_actor(config, item, path):  # kept aside, made again
            set_aside(config.out, item)
        progress.start(item)
        clock = Clock()
        if item.kind == "subset":  # the first demos of acting_40 (acting, acting_<N>): no collection of its own
            path.unlink(missing_ok=True)  # derived: rewritten from acting_40, which is kept
            n = write_first_episodes(files[item.dataset], path, item.count)
            summary = {"items": n, "from": item.dataset}
        elif item.kind == UNION_KIND:  # f^r's scripted rollouts and π^a's, in one set
            parts = [folder / f"{name}.hdf5" for name in UNION_PARTS]
            summary = {"items": write_restab_union(parts, path), "from": [p.stem for p in parts]}
        else:
            actor = {}
            if item.name == ACTOR_ROLLOUTS:  # π^a acts, on the seeds after the scripted set's
                scripted = dataset_size(config.preset, DATASETS["restab"][1])
                actor = {
                    "actor": str(config.out / "models" / task / "acting"),
                    "seed": COLLECT_SEED_BASE["restab"] + scripted,
                }
            # A dataset a stopped run left unfinished is continued from its next seed, never deleted (what one
            # uninterrupted run would have written; collected with other settings, it is refused with its name).
            summary = collect(
                CollectConfig(
                    task=task,
                    kind=item.kind,
                    out=path,
                    n=item.count,
                    width=config.width,
                    height=config.height,
                    progress_bar=config.progress,
                    resume=path.exists(),
                    **actor,
                    **_engine_fields(CollectConfig, config),
                )
            )
        summary |= clock.record()
        if (inputs := item_inputs(config.out, item)) is not None:
            summary["inputs"] = inputs
        atomic_write_text(done, json.dumps(summary))
        progress.finish(item, summary["wall_s"])
    return files


def _begun_by_another_actor(config: ReproduceConfig, item: StageItem, path: Path) -> bool:
    """``path`` holds unfinished rollouts of π^a (:data:`ACTOR_ROLLOUTS`) that another π^a than the run's
    ``models/<task>/acting`` began (retrained, or kept anew by ``--acting-seeds``, since a stop)."""
    from buds.collection.collect import env_args_of
    from buds.collection.episode import actor_model

    if item.name != ACTOR_ROLLOUTS or not path.exists():
        return False
    began = env_args_of(path).get("actor_model")
    return began is not None and began != actor_model(config.out / "models" / item.task / "acting")


def train_job_for(config: ReproduceConfig, item: StageItem, files: dict[str, Path] | None = None) -> TrainJob:
    """The :class:`TrainJob` of a ``train`` item: its preset (tiny: quick's, cut to a few steps) and its dataset
    (``files[dataset]``, default the run's ``data/<task>/<dataset>.hdf5``)."""
    preset = "quick" if config.preset == "tiny" else config.preset
    seed = candidate_seed(item.name)  # one of π^a's candidates (``acting_seeds`` > 1): π^a with its own seed
    kind, dataset = models_for(item.task, config.only_methods, config.demos, config.restab_actor_rollouts)[
        "acting" if seed is not None else item.name
    ]
    policy = config.overrides.get(kind, {}).get("policy", DEFAULT_POLICY)
    given = config.overrides.get(kind, {})
    overrides = {**task_overrides(kind, item.task, preset, policy), **given}
    if seed is not None:
        overrides["seed"] = overrides.get("seed", 0) + seed
    if config.preset == "tiny":
        overrides = {
            "epochs": 1,
            **({"steps_per_epoch": 2} if kind in ("acting", "bc-stabilizer", "monolithic") else {}),
            # Thin networks: a tiny end-to-end run's folder was 2.4 GB at full width (57-MB point models, 172-MB
            # resume states), 1.5 GB at a quarter (tests/pipeline/test_reproduce_tiny.py).
            **({"augment_factor": 1, "width": 0.25} if kind in ("keypoint", "grasp", "restab") else {}),
            **overrides,
        }
    if dataset == MIXED and "epochs" not in given:  # f^r: the scripted set's steps
        epochs = overrides.get("epochs", PRESET_VALUES[(kind, preset)]["epochs"])
        overrides["epochs"] = mixed_epochs(epochs, item.task, config.restab_actor_rollouts)
    run_dir = config.out / "models" / item.task / item.name
    side_by_side = config.jobs > 1 or bool(config.ray)
    overrides |= {
        "data": str((files or {}).get(dataset, config.out / "data" / item.task / f"{dataset}.hdf5")),
        "out": str(run_dir),
        "progress": config.progress and not side_by_side,
    }
    if config.device != "cpu":
        overrides["device"] = config.device
    return TrainJob(
        item.key, kind, preset, overrides, log=str(run_dir / "train.log") if side_by_side else "",
        threads=config.train_threads,
    )  # fmt: skip


def train_stage(
    config: ReproduceConfig,
    task: str,
    files: dict[str, Path],
    progress: PipelineProgress | None = None,
    after_acting: bool = False,
) -> dict[str, Path]:
    """Every model of ``task`` whose dataset needs no trained π^a, or (``after_acting``) those whose dataset does
    (f^r on π^a's rollouts), ``config.jobs`` at a time (the longest expected first); returns name -> run folder."""
    progress = progress or PipelineProgress([], {}, enabled=False)
    items = train_items(config, task, after_acting)
    todo, select = [], []
    for item in items:
        if is_done(config.out, item):
            progress.reuse(item)
            continue
        if done_file(config.out, item).exists():  # trained on older data, or selected among older candidates
            set_aside(config.out, item)
        (select if item.kind == SELECT_KIND else todo).append(item)
    for item in select:
        unselected = config.out / "models" / task / item.name
        if unselected.exists():
            raise ConfigError(
                f"{unselected} holds a π^a trained without selection (an earlier run without --acting-seeds); "
                f"move it away (it is the same training as acting_seed0: renaming it to that reuses it) and rerun"
            )
    if config.jobs > 1 or config.ray:
        estimates = progress.estimates or estimate_items(config, todo)
        todo.sort(key=lambda i: -estimates[i.key].seconds)
    by_key = {i.key: i for i in todo}
    jobs = [train_job_for(config, item, files) for item in todo]

    def finished(job: TrainJob, record: dict) -> None:
        item = by_key[job.key]
        if (inputs := item_inputs(config.out, item)) is not None:  # the data it trained on
            atomic_write_text(inputs_file(config.out, item), json.dumps({"inputs": inputs}))
        progress.finish(item, record["wall_s"])

    if config.ray:
        _train_on_ray(config, jobs, progress, by_key, finished)
    else:
        run_train_jobs(jobs, config.jobs, on_start=lambda job: progress.start(by_key[job.key]), on_finish=finished)
    for item in select:
        _select_acting(config, item, progress)
    return {item.name: config.out / "models" / task / item.name for item in items}


def _select_acting(config: ReproduceConfig, item: StageItem, progress: PipelineProgress) -> None:
    """π^a's candidates (``acting_seed<k>``) in BUDS on the selection seeds; the best is copied to ``acting``
    with ``selection.json``, and the selection's own time to its ``wall_s.json``."""
    from buds.evaluation.select import SelectConfig, select_part
    from buds.pipeline.plan import acting_candidates

    models = config.out / "models"
    # Where f^r trains on π^a's rollouts it does not exist yet: the candidates run beside the oracle f^r.
    restab = models_for(item.task, config.only_methods, config.demos, config.restab_actor_rollouts).get("restab")
    method = "buds+oracle-restab" if restab and restab[1] == MIXED else "buds"
    progress.start(item)
    clock = Clock()
    record = select_part(
        SelectConfig(
            task=item.task,
            models=str(models),
            candidates=tuple(str(models / item.task / c) for c in acting_candidates(config.acting_seeds)),
            out=str(models / item.task / item.name),
            trials=config.n_selection_trials,
            workers=config.workers,
            width=config.width,
            height=config.height,
            ray=config.ray,
            method=method,
        )
    )
    times = clock.record()
    atomic_write_text(models / item.task / item.name / "wall_s.json", json.dumps(times))
    atomic_write_text(inputs_file(config.out, item), json.dumps({"inputs": item_inputs(config.out, item)}))
    progress.finish(item, times["wall_s"])
    if config.progress:
        scores = ", ".join(f"{Path(c['candidate']).name} {100 * c['mean']:.0f} %" for c in record["candidates"])
        print(f"[reproduce] {item.task}: π^a kept {Path(record['chosen']).name} ({scores})", flush=True)


def _train_on_ray(config: ReproduceConfig, jobs: list[TrainJob], progress, by_key, finished) -> None:
    """The trainings as Ray tasks, one GPU each with ``device=cuda``: each reads its dataset at its path under
    ``config.out`` (which every node must see there) and sends its run folder back, which this process writes."""
    if not jobs:  # every model reused, or none in this part of the stage (no f^r after π^a)
        return
    from buds.parallel import imap_jobs
    from buds.pipeline.train_jobs import train_job_shipped, write_shipped

    for job in jobs:
        progress.start(by_key[job.key])
    gpus = 1.0 if config.device.startswith("cuda") else 0.0
    for index, (record, files) in imap_jobs(
        train_job_shipped, jobs, ray_address=config.ray, gpus_per_job=gpus, lookahead=len(jobs)
    ):
        write_shipped(jobs[index], files)
        finished(jobs[index], record)


def eval_stage(config: ReproduceConfig, task: str, progress: PipelineProgress | None = None) -> list[dict]:
    """Every evaluation row of ``task``; returns the eval objects."""
    from buds.evaluation.evaluate import EvalConfig
    from buds.evaluation.evaluate import run as evaluate

    progress = progress or PipelineProgress([], {}, enabled=False)
    folder = config.out / "eval"
    folder.mkdir(parents=True, exist_ok=True)
    videos = config.out / "videos"
    videos.mkdir(parents=True, exist_ok=True)
    results = []
    seen_video: set[str] = set()
    for item in eval_items(config, task):
        row = item.row
        path = done_file(config.out, item)
        if is_done(config.out, item):
            progress.reuse(item)
            results.append(json.loads(path.read_text()))
            continue
        if path.exists():  # made with other models or another trial count: kept aside, evaluated again
            set_aside(config.out, item)
        video = ""
        if config.videos and row.method not in seen_video and row.variant == "train":
            video = str(videos / f"{task}__{row.method}.mp4")
            seen_video.add(row.method)
        progress.start(item)
        clock = Clock()
        result = evaluate(
            EvalConfig(
                task=task,
                method=row.method,
                models=str(config.out / "models"),
                variant=row.variant,
                start=row.start,
                trials=config.n_trials,
                width=config.width,
                height=config.height,
                video=video,
                progress_bar=config.progress,
                **_engine_fields(EvalConfig, config),
            )
        )
        result |= clock.record() | {"inputs": item_inputs(config.out, item)}
        atomic_write_text(path, json.dumps(result))
        results.append(result)
        progress.finish(item, result["wall_s"])
    return results


def run(config: ReproduceConfig) -> dict:
    """The whole pipeline; returns the ``results.json`` object.

    Raises:
        LockError: another ``buds reproduce`` writes into ``config.out``.
    """
    clock = Clock()
    if config.out.exists() and not config.out.is_dir():
        raise ConfigError(f"--out {config.out} is an existing file, not a folder; choose another path")
    config.out.mkdir(parents=True, exist_ok=True)
    with WriterLock(config.out):  # one reproduce per output folder
        return _run_locked(config, clock)


def selections(config: ReproduceConfig) -> dict[str, dict]:
    """Per task, the ``selection.json`` of its π^a (``acting_seeds`` > 1), where one was made."""
    from buds.evaluation.select import SELECTION_FILE

    found = {}
    for task in config.task_list:
        path = config.out / "models" / task / "acting" / SELECTION_FILE
        if path.exists():
            found[task] = json.loads(path.read_text())
    return found


def stage_records(config: ReproduceConfig, items: list[StageItem], made: set[str], totals: dict) -> dict:
    """``results.json``'s ``"stages"``: every item's recorded ``{"wall_s", "cpu_s", "reused"}`` (a reused item's
    times are those recorded when an earlier run made it), then this run's totals per task and stage
    (``collect/marker_cap``), per stage (``collect``) and of the whole run (``all``), each with its item count
    and how many of them were reused."""
    stages: dict[str, dict] = {}
    for item in items:
        record = item_record(config.out, item) or {"wall_s": 0.0, "cpu_s": None}
        stages[item.key] = {**record, "reused": item.key not in made}
    for key, total in totals.items():
        inside = [i for i in items if key == "all" or i.key.startswith(key + "/")]
        stages[key] = {**total, "items": len(inside), "reused": sum(i.key not in made for i in inside)}
    return stages


def _add(totals: dict[str, dict], key: str, record: dict) -> None:
    """Add a clock's ``wall_s`` and ``cpu_s`` to ``totals[key]``."""
    old = totals.get(key, {"wall_s": 0.0, "cpu_s": 0.0})
    totals[key] = {k: old[k] + record[k] for k in ("wall_s", "cpu_s")}


def _run_locked(config: ReproduceConfig, clock: Clock) -> dict:
    from buds.pipeline.report import demo_curve, write_report

    items = stage_items(config)
    estimates = estimate_items(config, items)
    progress = PipelineProgress(items, estimates, config.progress, parallel={"train": config.jobs})
    totals: dict[str, dict] = {}
    rows = []
    for task in config.task_list:
        files: dict[str, Path] = {}
        for after_acting in (False, True):  # then f^r's rollouts of the trained π^a and f^r on them, if any
            c = Clock()
            files |= collect_stage(config, task, progress, after_acting)
            _add(totals, f"collect/{task}", c.record())
            c = Clock()
            train_stage(config, task, files, progress, after_acting)
            _add(totals, f"train/{task}", c.record())
        c = Clock()
        rows += eval_stage(config, task, progress)
        totals[f"eval/{task}"] = c.record()
    for stage in STAGES:
        totals[stage] = {k: sum(totals[f"{stage}/{t}"][k] for t in config.task_list) for k in ("wall_s", "cpu_s")}
    totals["all"] = clock.record()
    progress.done()
    results = {
        "preset": config.preset,
        "tasks": list(config.task_list),
        "wall_s": totals["all"]["wall_s"],
        "jobs": config.jobs,
        "versions": versions(),
        "rows": rows,
        "stages": stage_records(config, items, progress.made, totals),
    }
    if config.demos:
        results["demos"] = demo_curve(rows, config.task_list, config.demos)
    if config.acting_seeds > 1:
        results["selection"] = selections(config)
    if config.profile:
        from buds.pipeline.profile import profile_run

        if config.progress:
            print("[reproduce] profiling a piece of each stage kind", flush=True)
        results["profile"] = profile_run(config)
    atomic_write_text(config.out / "results.json", json.dumps(results, indent=1))
    write_report(config.out, results)
    if config.progress:
        print(f"[reproduce] done in {results['wall_s'] / 60:.1f} min: {config.out / 'report.md'}", flush=True)
    return results


__all__ = ["ReproduceConfig", "Row", "dataset_size", "run"]
