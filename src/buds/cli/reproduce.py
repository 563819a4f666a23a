"""``buds reproduce``: the main job — collect, train, evaluate every method, write the report."""

from __future__ import annotations

import argparse
from pathlib import Path

from buds.cli.options import count, default_workers, folder, nonnegative, workers
from buds.errors import ConfigError

NAME = "reproduce"
HELP = "collect → train → evaluate every method → report.md with the paper's Tables 1 and 2"


def demo_counts(text: str) -> tuple[int, ...]:
    """``--demos``: comma-separated numbers of demonstrations, each 1 to 40 (:func:`buds.pipeline.plan.check_demos`)."""
    from buds.pipeline.plan import check_demos

    parts = [part.strip() for part in text.split(",") if part.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"{text!r}: give comma-separated numbers of demos, e.g. 5,10,20,40")
    try:
        return check_demos(tuple(count(part) for part in parts))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    from buds.pipeline.plan import DEFAULT_TASK, benchmark_tasks

    p.add_argument(
        "--task", default=DEFAULT_TASK, help=f"one of {', '.join(benchmark_tasks())}, or all (default {DEFAULT_TASK})"
    )
    p.add_argument(
        "--preset",
        default="quick",
        choices=["quick", "paper", "tiny"],
        help="quick: this CPU; paper: the paper's hyperparameters (GPU); tiny: a smoke test",
    )
    p.add_argument("--out", type=folder, default=Path("runs/reproduce"), help="output folder (reruns reuse it)")
    p.add_argument("--trials", type=count, default=None, help="evaluation trials per row (default 10; tiny: 2)")
    p.add_argument(
        "--workers",
        type=workers,
        default=default_workers(2),
        help="parallel evaluation processes (default 2, at most the CPU cores)",
    )
    p.add_argument("--methods", default="", help="comma-separated methods to evaluate (default: all)")
    p.add_argument("--no-videos", action="store_true", help="skip the rollout videos")
    p.add_argument(
        "--demos",
        type=demo_counts,
        default=(),
        metavar="N,N,...",
        help="the data-efficiency curve: train π^a on the first N demos of acting_40 for each N (1 to 40; 20 and 40 "
        "reuse the acting and acting_40 models) and report BUDS success against N (default: no curve)",
    )
    p.add_argument(
        "--acting-seeds",
        type=count,
        default=1,
        metavar="K",
        help="train π^a with K seeds and keep the one BUDS does best with on selection seeds 101000+, apart from "
        "the report's (default 1: one π^a, no selection; each more seed costs one π^a training)",
    )
    p.add_argument(
        "--selection-trials",
        type=count,
        default=None,
        help="BUDS trials per π^a candidate of that selection (default 20; tiny: 2)",
    )
    p.add_argument(
        "--restab-actor-rollouts",
        type=nonnegative,
        default=None,
        metavar="N",
        help="rollouts of the trained π^a added to f^r's 20 scripted ones, f^r training after π^a (default: the "
        "task's, Cut Vegetable 20, the others 0; 0: scripted rollouts only, as the paper)",
    )
    p.add_argument(
        "--jobs",
        type=workers,
        default=1,
        help="trainings of a task side by side, one process each (at most the CPU cores; default 1: one after "
        "another in this process, faster on a 2-core machine that other work shares)",
    )
    p.add_argument(
        "--train-threads",
        type=nonnegative,
        default=1,
        help="torch threads per training (default 1; 0: torch's default, the cores)",
    )
    p.add_argument("--device", default="cpu", help="where models train: cpu or cuda (default cpu)")
    p.add_argument(
        "--ray",
        default="",
        metavar="ADDRESS",
        help="run collection episodes, evaluation trials and trainings as tasks of this running Ray cluster "
        "(HOST:PORT, auto); keep the cluster on a private network",
    )
    p.add_argument("--profile", action="store_true", help="after the run, profile each stage kind into the report")
    p.add_argument("--dry-run", action="store_true", help="print the plan and its expected times; write nothing")
    p.add_argument("--no-progress", action="store_true", help="print no progress lines or bars")


def main(args: argparse.Namespace) -> int:
    from buds.pipeline.reproduce import ReproduceConfig, run

    config = ReproduceConfig(
        tasks=tuple(t.strip() for t in args.task.split(",")),
        preset=args.preset,
        out=args.out,
        trials=args.trials,
        workers=args.workers,
        videos=not args.no_videos,
        only_methods=tuple(m.strip() for m in args.methods.split(",") if m.strip()),
        progress=not args.no_progress,
        jobs=args.jobs,
        train_threads=args.train_threads,
        device=args.device,
        profile=args.profile,
        ray=args.ray,
        demos=args.demos,
        acting_seeds=args.acting_seeds,
        selection_trials=args.selection_trials,
        restab_actor_rollouts=args.restab_actor_rollouts,
    )
    if args.dry_run:
        from buds.pipeline.dryrun import plan_text

        print(plan_text(config))
        return 0
    run(config)
    print((args.out / "report.md").read_text())
    return 0
