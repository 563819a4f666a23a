"""Wall time of a task's trainings one after another (``--runs 1x0``: ``--jobs 1``, this process's torch
threads; ``1x1``: one thread) against side by side (``2x1``: ``--jobs 2``, one thread
each), on the datasets of an existing ``buds reproduce`` run.

Usage::

    python benchmarks/bench_train_jobs.py --data runs/reproduce/data/marker_cap --preset tiny
    python benchmarks/bench_train_jobs.py --data runs/reproduce/data/marker_cap --preset quick \\
        --models keypoint restab

Prints one JSON object per run: the stage's wall and CPU seconds, each model's, and the load average
before and after (other work on the cores changes every figure).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import buds.pipeline.items as items_module
from buds.pipeline.clock import Clock
from buds.pipeline.plan import MODELS
from buds.pipeline.progress import PipelineProgress
from buds.pipeline.reproduce import ReproduceConfig, train_stage


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True, help="a run's data/<task> folder")
    p.add_argument("--preset", default="tiny", choices=("tiny", "quick", "paper"))
    p.add_argument("--models", nargs="+", choices=list(MODELS), help="default: every model with its dataset in --data")
    p.add_argument(
        "--runs",
        nargs="+",
        default=["1x0", "2x1"],
        help="JOBSxTHREADS per run: trainings side by side x torch threads each (0: the default, this process's)",
    )
    p.add_argument("--epochs", type=int, help="override every model's epochs (a shorter measurement)")
    args = p.parse_args()
    task = args.data.name
    files = {f.stem: f for f in args.data.glob("*.hdf5")}
    wanted = args.models or [m for m, (_, dataset) in MODELS.items() if dataset in files]
    only = {k: v for k, v in MODELS.items() if k in wanted}
    real = items_module.models_for

    def chosen_models(t: str, methods: tuple[str, ...] = (), demos=(), rollouts: int | None = None) -> dict:
        return {k: v for k, v in real(t, methods, demos, rollouts).items() if k in only}

    items_module.models_for = chosen_models  # train only --models
    overrides = {kind: {"epochs": args.epochs} for kind, _ in MODELS.values()} if args.epochs else {}
    for spec in args.runs:
        jobs, threads = (int(x) for x in spec.split("x"))
        with tempfile.TemporaryDirectory(prefix="buds_bench_jobs_") as tmp:
            config = ReproduceConfig(tasks=(task,), preset=args.preset, out=Path(tmp), jobs=jobs, train_threads=threads,
                                     progress=False, overrides=overrides, restab_actor_rollouts=0)  # fmt: skip
            load_before = os.getloadavg()
            clock = Clock()
            progress = PipelineProgress([], {}, enabled=False)
            train_stage(config, task, files, progress)
            stage = clock.record()
            models = {
                name: json.loads((Path(tmp) / "models" / task / name / "wall_s.json").read_text()) for name in only
            }
            print(json.dumps({"jobs": jobs, "train_threads": threads, "preset": args.preset, "epochs": args.epochs, "stage": stage, "models": models,
                              "load_before": load_before, "load_after": os.getloadavg()}), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
