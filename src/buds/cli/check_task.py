"""``buds check-task``: the scripted actor under four stabilizer conditions (oracle, none, poor, no_restab)."""

from __future__ import annotations

import argparse
import json

from buds.cli.options import count, nonnegative, workers

NAME = "check-task"
HELP = "check that a task needs its stabilizer: scripted actor under oracle/none/poor/no_restab holds"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="task name (see `buds render --help`)")
    p.add_argument("--variant", default="train", help="object variant (train, easy, hard, ...)")
    p.add_argument("--start", default=None, help="start condition where the task has one (jacket_zip: clean|occluded)")
    p.add_argument("--trials", type=count, default=20, help="episodes per condition")
    p.add_argument("--seed", type=nonnegative, default=0, help="first seed")
    p.add_argument("--workers", type=workers, default=1, help="parallel processes (at most the CPU cores)")
    p.add_argument("--conditions", default="oracle,none,poor,no_restab", help="comma-separated conditions")
    p.add_argument("--json", action="store_true", help="print only the JSON object")


def main(args: argparse.Namespace) -> int:
    from buds.evaluation.check_task import CheckTaskConfig, run

    config = CheckTaskConfig(
        task=args.task,
        variant=args.variant,
        start=args.start,
        trials=args.trials,
        seed=args.seed,
        workers=args.workers,
        conditions=tuple(c.strip() for c in args.conditions.split(",") if c.strip()),
    )
    summary = run(config, progress_bar=not args.json)
    if args.json:
        print(json.dumps(summary))
    else:
        for cond, r in summary["conditions"].items():
            print(f"{cond:>10}: {r['mean']:.3f} ± {r['std']:.3f}")
    return 0
