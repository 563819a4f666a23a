"""Keypoint models on held-out seeds: median pixel and world error and in-region rate of a trained f^k or f^g.

Collects a held-out keypoint (or grasp) set from seeds the training never used (``buds.seeds`` block
``keypoint_heldout``) in the plain scene of the closed-loop trials (``--random-colours``: a
training set's random colours), runs the trained model on it and prints one JSON object. Usage::

    python benchmarks/bench_keypoint.py --task marker_cap --model runs/reproduce/models/marker_cap/keypoint
    python benchmarks/bench_keypoint.py --task marker_cap --kind grasp --model runs/reproduce/models/marker_cap/grasp
"""

from __future__ import annotations

import argparse
import contextlib
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from buds.cli.options import RANDOM_COLOURS_CHOICES, random_colours
from buds.collection import CollectConfig
from buds.collection import run as collect
from buds.data.episodes import read_env_meta
from buds.data.keypoints import read_keypoint_set
from buds.policy.learned import load_point_model
from buds.seeds import COLLECT_SEED_BASE
from buds.training.keypoint import keypoint_metrics, seen_surface_z


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", required=True)
    p.add_argument("--model", required=True, type=Path, help="a keypoint or grasp run folder")
    p.add_argument("--kind", default="keypoint", choices=("keypoint", "grasp"))
    p.add_argument("--n", type=int, default=30, help="held-out images")
    p.add_argument("--variant", default="train")
    p.add_argument(
        "--random-colours",
        type=random_colours,
        metavar=RANDOM_COLOURS_CHOICES,
        default="",
        help="random colours as in a training set (default none: the plain scene the closed-loop trials see)",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--data", type=Path, help="an existing held-out set (default: collect one)")
    source.add_argument("--save", type=Path, help="keep the collected held-out set at this path (default: deleted)")
    args = p.parse_args()

    t0 = time.perf_counter()
    if args.data is not None:
        ks, variant = read_keypoint_set(args.data), read_env_meta(args.data).get("variant", "?")
    else:
        keep = args.save is not None
        with contextlib.nullcontext() if keep else tempfile.TemporaryDirectory(prefix="buds_heldout_") as tmp:
            data = args.save if keep else Path(tmp) / f"{args.kind}.hdf5"
            collect(
                CollectConfig(
                    task=args.task,
                    kind=args.kind,
                    out=data,
                    n=args.n,
                    variant=args.variant,
                    seed=COLLECT_SEED_BASE["keypoint_heldout"],
                    random_colours=args.random_colours,
                    progress_bar=False,
                )
            )
            ks, variant = read_keypoint_set(data), args.variant
    collect_s = time.perf_counter() - t0
    # The runtime's model: coarse to fine where the run folder holds a refine/ model; the coarse one alone too.
    net = load_point_model(args.model, ks.cameras[0]).net
    coarse = getattr(net, "coarse", None)
    t0 = time.perf_counter()
    pred = np.asarray(net.predict(ks.images))
    infer_ms = (time.perf_counter() - t0) / len(ks) * 1000
    surface_z = seen_surface_z(ks, args.kind)
    metrics = keypoint_metrics(pred, ks, np.arange(len(ks)), surface_z)
    if coarse is not None:
        alone = keypoint_metrics(np.asarray(coarse.predict(ks.images)), ks, np.arange(len(ks)), surface_z)
        metrics.update({f"coarse_{k}": v for k, v in alone.items()})
    print(
        json.dumps(
            {
                "task": args.task,
                "kind": args.kind,
                "variant": variant,
                "images": len(ks),
                "image_size": list(ks.images.shape[2:0:-1]),
                **metrics,
                "infer_ms_per_image": infer_ms,
                "collect_s": collect_s,
            }
        )
    )


if __name__ == "__main__":
    main()
