"""``buds select``: keep the best of several trained candidates for one part, by BUDS rollouts on selection seeds
(see :mod:`buds.evaluation.select`)."""

from __future__ import annotations

import argparse
import json
import logging

from buds.cli.options import count, image_side, nonnegative, workers

NAME = "select"
HELP = "keep the best of several trained candidates of one part (e.g. π^a seeds) by BUDS rollouts on selection seeds"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from buds.evaluation.select import PARTS, SELECTION_SEED_OFFSET

    p.add_argument("--task", required=True, help="registered task name")
    p.add_argument("--models", required=True, help="models folder MODELS/<task>/<part>/ with every other part")
    p.add_argument(
        "--candidates", required=True, help="comma-separated `buds train` run folders of the candidates (≥ 2)"
    )
    p.add_argument("--out", required=True, help="new folder: a copy of the chosen candidate, with selection.json")
    p.add_argument("--part", default="acting", choices=PARTS, help="the part the candidates fill (default acting)")
    p.add_argument("--trials", type=count, default=20, help="selection trials per candidate")
    p.add_argument(
        "--seed-offset",
        type=nonnegative,
        default=SELECTION_SEED_OFFSET,
        help=f"selection seeds start at 100000 + this (at least {SELECTION_SEED_OFFSET}: the report's rows use "
        "the seeds below)",
    )
    p.add_argument("--workers", type=workers, default=1, help="parallel processes (at most the CPU cores)")
    p.add_argument("--width", type=image_side, default=160, help="camera image width (as the report's rows)")
    p.add_argument("--height", type=image_side, default=120, help="camera image height (as the report's rows)")
    p.add_argument("--json", action="store_true", help="print the selection record as JSON")


def main(args: argparse.Namespace) -> int:
    from buds.evaluation.select import SelectConfig, select_part

    logging.basicConfig(level=logging.ERROR)
    config = SelectConfig(
        task=args.task,
        models=args.models,
        candidates=tuple(c for c in args.candidates.split(",") if c),
        out=args.out,
        part=args.part,
        trials=args.trials,
        seed_offset=args.seed_offset,
        workers=args.workers,
        width=args.width,
        height=args.height,
    )
    record = select_part(config)
    if args.json:
        print(json.dumps(record, indent=2))
    else:
        for c in record["candidates"]:
            mark = "*" if c["candidate"] == record["chosen"] else " "
            print(f"{mark} {100 * c['mean']:5.1f} %  {c['candidate']}  failures {c['failures']}")
        print(f"chosen: {record['chosen']} -> {args.out}")
    return 0
