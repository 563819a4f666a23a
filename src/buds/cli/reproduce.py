"""``buds reproduce``: the main job — collect, train, evaluate every method, write the report."""

from __future__ import annotations

import argparse
from pathlib import Path

from buds.cli.options import count, default_workers, folder, workers

NAME = "reproduce"
HELP = "collect → train → evaluate every method → report.md with the paper's Tables 1 and 2"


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
    )
    run(config)
    print((args.out / "report.md").read_text())
    return 0
