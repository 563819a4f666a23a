"""``buds teleop --out FILE (--task T | --config FILE [--dry-run])``: acting demonstrations by SpaceMouse or
keyboard while the stabilizer holds a labelled point, in simulation or on the real cell."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from buds.errors import ConfigError

NAME = "teleop"
HELP = "record acting demonstrations by SpaceMouse or keyboard while the stabilizer holds (sim or real)"
DEVICES = ("keyboard", "spacemouse")


def add_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--task", help="simulated task (the oracle gives the point to hold unless --hold-* is set)")
    where.add_argument("--config", type=Path, help="the real cell's config file")
    p.add_argument("--dry-run", action="store_true", help="with --config: fake UR controllers, recorded frames")
    p.add_argument("--out", type=Path, required=True, help="episode file (appended to)")
    p.add_argument("--device", default="keyboard", help="keyboard | spacemouse")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--hold-pixel", type=float, nargs=2, metavar=("U", "V"), help="pixel of the keypoint camera to hold")
    p.add_argument("--hold-point", type=float, nargs=3, metavar=("X", "Y", "Z"), help="world point (m) to hold")
    p.add_argument("--speed", type=float, default=0.01, help="command per step at full deflection (m or rad)")
    p.add_argument("--max-step", type=float, default=0.01, help="largest sent component per step")
    p.add_argument("--max-steps", type=int, default=300, help="steps per episode before it is finished")
    p.add_argument("--seed", type=int, default=0, help="first simulated episode's seed")


def _device(name: str):
    if name == "keyboard":
        from buds.collection.teleop_input import KeyboardInput

        return KeyboardInput()
    if name == "spacemouse":
        from buds.real.spacemouse import SpaceMouseInput

        return SpaceMouseInput()
    raise ConfigError(f"--device {name!r}; valid devices: {list(DEVICES)}")


def main(args: argparse.Namespace) -> int:
    from buds.collection.teleop import LabelledPoint, TeleopConfig, TeleopSession

    device = _device(args.device)
    cleanup = []
    try:
        if args.task:
            from buds.policy.oracle import OracleStabilizePoint
            from buds.runtime.sim_robot import SimRobot
            from buds.sim.env import BudsEnv

            env = BudsEnv(task=args.task)
            cleanup.append(env.close)
            state = {"seed": args.seed - 1}
            space = env.task.actor_space

            def start(rerecord: bool):
                if not rerecord:
                    state["seed"] += 1
                obs, _ = env.reset(seed=state["seed"])
                camera = env.task.keypoint_camera
                model = OracleStabilizePoint(env)
                if args.hold_pixel or args.hold_point:
                    model = LabelledPoint(camera, args.hold_pixel, args.hold_point)
                return SimRobot(env, obs), model

            from buds.data.restab import restab_source_meta
            from buds.sim.env import static_calibration

            calibration = static_calibration(args.task, env.width, env.height)
            meta = restab_source_meta(args.task, calibration, env.task.stabilizer_arm)
        else:
            from buds.real.clock import SimulatedClock, SystemClock
            from buds.real.config import load_config
            from buds.real.run import build_robot, recording_meta

            config = load_config(args.config)
            if not (args.hold_pixel or args.hold_point):
                raise ConfigError("on the real cell, label the point to hold: --hold-pixel U V or --hold-point X Y Z")
            clock = SimulatedClock() if args.dry_run else SystemClock()
            robot = build_robot(config, args.dry_run, clock, None)
            cleanup.append(robot.stop)
            robot.connect()
            space = config.action_space
            model = LabelledPoint(config.keypoint_camera, args.hold_pixel, args.hold_point)

            def start(rerecord: bool):
                if not args.dry_run:
                    input("reset the scene for the next demonstration, then press Enter ")
                return robot, model

            meta = recording_meta(robot, args.config)
        print("keys: a/d s/w f/r move x/y/z (j/l k/i u/o turn), Enter finish, x discard, z re-record, q quit")
        config = TeleopConfig(args.out, args.episodes, args.speed, args.max_step, space, args.max_steps, meta)
        summary = TeleopSession(start, device, config).run()
    finally:
        for fn in reversed(cleanup):
            fn()
        if hasattr(device, "close"):
            device.close()
    print(
        f"kept {summary.kept} ({summary.lengths} steps), discarded {summary.discarded}, re-recorded {summary.rerecorded}",
        file=sys.stderr,
    )
    return 0
