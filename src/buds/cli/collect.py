"""``buds collect``: datasets from scripted experts and oracles in simulation."""

from __future__ import annotations

import argparse

from buds.cli.options import RANDOM_COLOURS_CHOICES, count, image_size, new_file, nonnegative, random_colours, workers

NAME = "collect"
HELP = "record a dataset in simulation (acting, keypoint, grasp, restab, stabilizer or bimanual)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from buds.collection import DEFAULT_N, KINDS

    p.add_argument("--task", required=True)
    p.add_argument("--kind", required=True, choices=KINDS)
    p.add_argument(
        "--n",
        type=count,
        default=None,
        help=f"items to record (default: the paper's: {DEFAULT_N}; keypoint: the task's own where it sets one, "
        "as buds reproduce collects, e.g. 60 for pepper_grinder)",
    )
    p.add_argument("--out", required=True, type=new_file, help="HDF5 file")
    existing = p.add_mutually_exclusive_group()
    existing.add_argument(
        "--resume", action="store_true", help="--out exists: add to it from the next unused seed, up to --n items"
    )
    existing.add_argument("--overwrite", action="store_true", help="--out exists: replace it")
    p.add_argument("--variant", default="train")
    p.add_argument("--start", default=None, help="start condition (jacket_zip: clean|occluded)")
    p.add_argument(
        "--seed", type=nonnegative, default=None, help="first seed (default: the kind's block in buds.seeds)"
    )
    p.add_argument("--size", type=image_size, default=(160, 120), help="WIDTHxHEIGHT")
    p.add_argument(
        "--noise",
        type=float,
        default=None,
        help="actor noise, a fraction of each phase's speed (default: the task's demo_noise for acting, else 0)",
    )
    p.add_argument(
        "--workers", type=workers, default=1, help="processes running episodes (at most the CPU cores; 1: this one)"
    )
    p.add_argument(
        "--ray",
        default="",
        metavar="ADDRESS",
        help="run the episodes as Ray tasks on the cluster at ADDRESS (HOST:PORT of a running "
        "cluster, see docs/cluster.md); needs pip install 'buds[cluster]'; --workers is then ignored",
    )
    p.add_argument(
        "--random-colours",
        type=random_colours,
        metavar=RANDOM_COLOURS_CHOICES,
        default=None,
        help="keypoint and grasp sets: table, a random table tint per episode (never grey, white or black); "
        "all, also random colours for the task's own parts (jacket_zip: slider and cloth, never an unseen "
        "jacket's), a third of each their own; so a point model does not learn its object by one colour "
        "(default: the task's choice for its keypoint and grasp sets, table for jacket_zip; none otherwise)",
    )
    p.add_argument("--no-progress", action="store_true", help="no bar of collected items (on stderr)")
    p.add_argument(
        "--actor",
        default="",
        metavar="RUN_DIR",
        help="restab only: this π^a run folder acts instead of the scripted actor, the oracle labelling "
        "(f^r learns the frames of the policy it runs beside); --resume into a copy of a scripted set adds them",
    )


def main(args: argparse.Namespace) -> int:
    from buds.collection import CollectConfig, run

    width, height = args.size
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
            resume=args.resume,
            overwrite=args.overwrite,
            workers=args.workers,
            ray=args.ray,
            actor=args.actor,
            random_colours=args.random_colours,
            progress_bar=not args.no_progress,
        )
    )
    redone = f"; the last seed's {summary['redone']} recorded again" if summary["redone"] else ""
    print(
        f"wrote {summary['new_items']} new {args.kind} items to {summary['out']} "
        f"({summary['items']} in all, from {summary['episodes']} episodes{redone})"
    )
    return 0
