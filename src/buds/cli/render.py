"""``buds render``: RGB, depth and calibration of every camera for one seeded scene."""

from __future__ import annotations

import argparse

from buds.cli.options import folder, image_size, nonnegative

NAME = "render"
HELP = "render every camera (RGB PNG, depth .npy + PNG, cameras.json) of a task's seeded scene"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--task", required=True, help="task name: workcell, pepper_grinder, jacket_zip, marker_cap, cut_vegetable"
    )
    p.add_argument("--variant", default="train", help="object variant")
    p.add_argument("--start", default=None, help="start condition (jacket_zip: clean|occluded)")
    p.add_argument("--seed", type=nonnegative, default=0)
    p.add_argument("--size", type=image_size, default=(160, 120), help="WIDTHxHEIGHT (the paper's is 640x480)")
    p.add_argument("--cameras", default="overhead,side,wrist", help="comma-separated camera names")
    p.add_argument("--out", required=True, type=folder, help="output folder")


def main(args: argparse.Namespace) -> int:
    from buds.sim.snapshot import RenderConfig, run

    width, height = args.size
    cameras = tuple(c.strip() for c in args.cameras.split(",") if c.strip())
    run(
        RenderConfig(
            task=args.task,
            out=args.out,
            seed=args.seed,
            width=width,
            height=height,
            variant=args.variant,
            start=args.start,
            cameras=cameras,
        )
    )
    print(f"wrote {', '.join(cameras)} images and cameras.json to {args.out}")
    return 0
