"""``buds bench sim``: simulator speed on this machine, as JSON."""

from __future__ import annotations

import argparse
import json

from buds.cli.options import count, image_size

NAME = "bench"
HELP = "benchmarks: `buds bench sim --task NAME` times control steps, physics, rendering and IK"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", choices=["sim"], help="what to benchmark")
    p.add_argument("--task", default="workcell")
    p.add_argument("--variant", default="train")
    p.add_argument("--size", type=image_size, default=(160, 120), help="WIDTHxHEIGHT of the camera images")
    p.add_argument("--steps", type=count, default=60, help="timed control steps")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def main(args: argparse.Namespace) -> int:
    from buds.sim.benchmark import SimBenchConfig, run

    width, height = args.size
    result = run(SimBenchConfig(task=args.task, variant=args.variant, width=width, height=height, steps=args.steps))
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>22}: {v:.2f}" if isinstance(v, float) else f"{k:>22}: {v}")
    return 0
