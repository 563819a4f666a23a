"""``buds collect``: datasets from scripted experts and oracles in simulation."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "collect"
HELP = "record a dataset in simulation (acting, keypoint, grasp, restab, stabilizer or bimanual)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from buds.collection import DEFAULT_N, KINDS

    p.add_argument("--task", required=True)
    p.add_argument("--kind", required=True, choices=KINDS)
    p.add_argument("--n", type=int, default=None, help=f"items to record (default: the paper's: {DEFAULT_N})")
    p.add_argument("--out", required=True, type=Path, help="HDF5 file (appended to if it exists)")
    p.add_argument("--variant", default="train")
    p.add_argument("--start", default=None, help="start condition (jacket_zip: clean|occluded)")
    p.add_argument("--seed", type=int, default=None, help="first seed (default: the kind's block in buds.seeds)")
    p.add_argument("--size", default="160x120", help="WIDTHxHEIGHT")
    p.add_argument(
        "--noise",
        type=float,
        default=None,
        help="actor noise, a fraction of each phase's speed (default: the task's demo_noise for acting, else 0)",
    )


def main(args: argparse.Namespace) -> int:
    from buds.collection import CollectConfig, run
    from buds.sim.snapshot import parse_size

    width, height = parse_size(args.size)
    summary = run(
        CollectConfig(
            task=args.task,
            kind=args.kind,
            out=args.out,
            n=args.n,
            variant=args.variant,
            start=args.start,
            seed=args.seed,
            width=width,
            height=height,
            noise=args.noise,
        )
    )
    print(f"wrote {summary['items']} {args.kind} items from {summary['episodes']} episodes to {summary['out']}")
    return 0
