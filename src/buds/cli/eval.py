"""``buds eval``: evaluate a method on a task over held-out seeds (see :mod:`buds.evaluation.evaluate`)."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from buds.cli.options import count, image_side, method, new_file, nonnegative, workers
from buds.evaluation.methods import DEMO_METHODS, METHODS

NAME = "eval"
HELP = "evaluate a method (buds, baselines, oracle) on a task: progress, failures, latency"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="registered task name")
    p.add_argument(
        "--method",
        required=True,
        type=method,
        metavar="METHOD",
        help=f"one of {', '.join(METHODS)}, or {DEMO_METHODS} (BUDS with π^a from MODELS/<task>/acting_<N>, "
        "trained on the first N demos)",
    )
    p.add_argument("--models", default="", help="models folder: MODELS/<task>/<part>/ (not needed for oracle)")
    p.add_argument("--variant", default="train", help="object variant (train, easy, hard, ...)")
    p.add_argument("--start", default="", help="start condition (Jacket Zip: clean, occluded)")
    p.add_argument("--trials", type=count, default=10)
    p.add_argument("--workers", type=workers, default=1, help="parallel processes (at most the CPU cores)")
    p.add_argument(
        "--ray",
        default="",
        metavar="ADDRESS",
        help="run the trials as Ray tasks on the cluster at ADDRESS (HOST:PORT of a running "
        "cluster, see docs/cluster.md); every node needs --models at the same path; needs pip install 'buds[cluster]'",
    )
    p.add_argument("--seed-offset", type=nonnegative, default=0, help="added to the evaluation seeds (100000 + i)")
    p.add_argument("--max-steps", type=nonnegative, default=0, help="step budget per trial (0: the task's)")
    p.add_argument("--width", type=image_side, default=160)
    p.add_argument("--height", type=image_side, default=120)
    p.add_argument("--video", type=new_file, default="", help="write an mp4 of the first trial here")
    p.add_argument("--video-camera", default="side")
    p.add_argument(
        "--restab-threshold",
        type=float,
        default=None,
        help="f^r's decision threshold (default: the one stored in the restab checkpoint, chosen on validation)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-progress", action="store_true", help="no bar of finished trials (on stderr)")
    p.add_argument("--out", type=new_file, default="", help="also write the JSON result to this file")


def main(args: argparse.Namespace) -> int:
    from buds.data.atomic import atomic_write_text
    from buds.evaluation.evaluate import EvalConfig, run

    logging.basicConfig(level=logging.ERROR)
    config = EvalConfig(
        task=args.task,
        method=args.method,
        models=args.models,
        variant=args.variant,
        start=args.start,
        trials=args.trials,
        workers=args.workers,
        ray=args.ray,
        seed_offset=args.seed_offset,
        max_steps=args.max_steps,
        width=args.width,
        height=args.height,
        video=str(args.video or ""),
        video_camera=args.video_camera,
        restab_threshold=args.restab_threshold,
        progress_bar=not args.no_progress,
    )
    result = run(config)
    text = json.dumps(result, indent=2)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(args.out), text + "\n")
    if args.json:
        print(text)
    else:
        lat = result["latency_ms"]
        print(f"{result['task']} / {result['method']}: {100 * result['mean']:.1f} ± {100 * result['std']:.1f} %")
        for t in result["trials"]:
            print(f"  seed {t['seed']}: progress {t['progress']:.2f}  failure {t['failure']}")
        print(f"  failures {result['failures']}  latency median {lat['median']} ms, p95 {lat['p95']} ms")
    return 0
