"""Wall time and final validation metrics of every training kind under a preset (default ``quick``).

Usage::

    python benchmarks/bench_train.py                       # synthetic data, every kind
    python benchmarks/bench_train.py --kinds keypoint --keypoint-data kp.hdf5 --restab-data rs.hdf5 \\
        --episode-data acting.hdf5 --epochs 5

Prints one JSON object: {kind: {"wall_s": ..., "metrics": {...}, "data": ...}}.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from buds.data.synthetic import write_episodes, write_keypoint_set, write_restab_set
from buds.training import KINDS, preset_config, run


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    p.add_argument("--preset", default="quick", choices=("quick", "paper"))
    p.add_argument("--keypoint-data", help="keypoint set for keypoint/grasp (default: synthetic)")
    p.add_argument("--restab-data", help="restab set (default: synthetic)")
    p.add_argument("--episode-data", help="episode file for acting/bc-stabilizer (default: synthetic)")
    p.add_argument("--monolithic-data", help="bimanual episode file (default: synthetic, 14-D actions)")
    p.add_argument("--epochs", type=int, help="override the preset's epochs")
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", help="folder for the runs (default: a temporary folder)")
    args = p.parse_args()

    root = Path(args.out or tempfile.mkdtemp(prefix="buds_bench_"))
    root.mkdir(parents=True, exist_ok=True)
    size = (160, 120)
    data = {
        "keypoint": args.keypoint_data or write_keypoint_set(root / "kp.hdf5", n=30, size=size, per_episode=1),
        "restab": args.restab_data or write_restab_set(root / "rs.hdf5", episodes=10, steps=20, size=size),
        "acting": args.episode_data or write_episodes(root / "ep.hdf5", episodes=10, steps=30, size=size),
    }
    data["grasp"] = data["keypoint"]
    data["bc-stabilizer"] = data["acting"]
    data["monolithic"] = args.monolithic_data or write_episodes(
        root / "ep14.hdf5", episodes=10, steps=30, size=size, action_dim=14
    )

    report = {}
    for kind in args.kinds:
        overrides = {"data": str(data[kind]), "out": str(root / kind), "device": args.device, "progress": False}
        if args.epochs:
            overrides["epochs"] = args.epochs
        config = preset_config(kind, args.preset, **overrides)
        start = time.perf_counter()
        result = run(config)
        report[kind] = {
            "wall_s": round(time.perf_counter() - start, 1),
            "epochs": config.epochs,
            "metrics": result.metrics,
            "data": str(data[kind]),
        }
    print(json.dumps({"preset": args.preset, "device": args.device, "runs": report}, indent=2))


if __name__ == "__main__":
    main()
