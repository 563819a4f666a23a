"""``buds run-real --config FILE [--dry-run]``: Algorithm 1 on the real cell, after a start-up checklist."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

NAME = "run-real"
HELP = (
    "run BUDS on two UR arms (start-up checklist, safety limits from the config); --dry-run: fake arms, recorded frames"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="the cell's config file (JSON; --print-config writes one)")
    p.add_argument("--out", type=Path, default=Path("runs/real"), help="folder for episode.json")
    p.add_argument("--dry-run", action="store_true", help="fake UR controllers and the config's recorded_frames")
    p.add_argument("--clock", default="system", help="system | simulated (dry runs only: as fast as possible)")
    p.add_argument("--record", type=Path, default=None, help="append the acting steps to this episode file")
    p.add_argument("--yes", action="store_true", help="confirm the operator checklist items without asking")
    p.add_argument("--print-config", action="store_true", help="print the default config file and exit")


def main(args: argparse.Namespace) -> int:
    from buds.real.config import RealConfig

    if args.print_config:
        print(json.dumps(RealConfig().to_dict(), indent=1))
        return 0
    if args.config is None:
        print("buds run-real: error: --config FILE is required (or --print-config)", file=sys.stderr)
        return 2
    from buds.real.operator import KeyboardOperator
    from buds.real.run import RunRealConfig, run

    def ask(item: str) -> bool:
        if args.yes:
            print(f"[--yes] {item}")
            return True
        return input(f"{item}? [y/N] ").strip().lower() in ("y", "yes")

    operator = None if args.dry_run else KeyboardOperator(sys.stdin)
    if not args.dry_run:
        print("keys (then Enter): d = task done, r = the actor lets go; Ctrl-C stops both arms")
    episode = run(
        RunRealConfig(args.config, args.out, args.dry_run, args.clock, args.record), ask=ask, operator=operator
    )
    log = episode.log
    print(f"episode ended {log.final_state} after {log.steps} steps: {log.reason}")
    if episode.safety_stop:
        print(f"safety stop: {episode.safety_stop}", file=sys.stderr)
    print(f"wrote {args.out / 'episode.json'}")
    return 0 if episode.ok else 1
