"""``buds run-real``: the BUDS runtime on the real cell, or ``--dry-run`` against the fake controller and
recorded frames. :func:`run` is what the command calls."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from buds.errors import ConfigError
from buds.policy.base import Components
from buds.real.calibration_file import read_calibration
from buds.real.checklist import run_checklist
from buds.real.clock import Clock, SimulatedClock, SystemClock
from buds.real.config import RealConfig, load_config
from buds.real.operator import NoOperator, Operator
from buds.real.robot import URBimanualRobot
from buds.real.session import RealEpisode, run_episode

log = logging.getLogger(__name__)
CLOCKS = ("system", "simulated")


@dataclass(frozen=True)
class RunRealConfig:
    """Arguments of :func:`run`.

    Attributes:
        config: the cell's config file (:mod:`buds.real.config`).
        out: folder for ``episode.json`` (the loop's log, the checklist, the safety stop).
        dry_run: fake UR controllers and ``recorded_frames`` instead of the cell.
        clock: ``system`` (real time) or ``simulated`` (a dry run as fast as the models allow; dry runs only).
        record: an episode file the acting steps (observation, action) are appended to, for labelling the
            restabilize frame afterwards (``buds annotate --episodes``); ``None``: nothing recorded.
    """

    config: Path
    out: Path
    dry_run: bool = False
    clock: str = "system"
    record: Path | None = None

    def __post_init__(self) -> None:
        if self.clock not in CLOCKS:
            raise ConfigError(f"clock={self.clock!r}; valid clocks: {list(CLOCKS)}")
        if self.clock == "simulated" and not self.dry_run:
            raise ConfigError("clock='simulated' is for --dry-run only; a real run uses the system clock")


def load_components(config: RealConfig) -> Components:
    """f^k, f^g (optional), f^r and π^a from ``config.models`` (``buds train`` run folders)."""
    from buds.policy.learned import load_bc_policy, load_point_model, load_restab

    root = Path(config.models) if config.models else None
    if root is None or not root.is_dir():
        raise ConfigError(f"models={config.models!r}: need a folder with keypoint, restab, acting (and grasp) runs")
    missing = [p for p in ("keypoint", "restab", "acting") if not (root / p).is_dir()]
    if missing:
        raise ConfigError(f"{root}: lacks {missing}; train them with `buds train KIND --out {root}/KIND`")
    restab = load_restab(root / "restab")
    grasp = load_point_model(root / "grasp", config.keypoint_camera) if (root / "grasp").is_dir() else None
    return Components(
        acting=load_bc_policy(root / "acting", (3,)),
        keypoint=load_point_model(root / "keypoint", config.keypoint_camera),
        grasp=grasp,
        restab=restab,
        restab_threshold=restab.threshold,
    )


def build_robot(config: RealConfig, dry_run: bool, clock: Clock, operator: Operator) -> URBimanualRobot:
    """The robot over ur-rtde and RealSense, or (dry run) over fake controllers and recorded frames."""
    calibration = read_calibration(config.calibration)
    if dry_run:
        from buds.real.fake_rtde import FakeCell
        from buds.real.recorded import RecordedCamera

        if not config.recorded_frames:
            raise ConfigError("a dry run replays recorded frames: set recorded_frames in the config file")
        factory = FakeCell(
            {c.ip: c.home_q for c in config.arms.values()}, {c.ip: c.tcp_offset for c in config.arms.values()}, clock
        )
        cameras = {n: RecordedCamera(config.recorded_frames, n, clock) for n in config.cameras}
    else:
        from buds.real.realsense import RealSenseCamera
        from buds.real.ur_arm import URRTDEFactory

        factory = URRTDEFactory()
        cameras = {n: RealSenseCamera(n, c, clock) for n, c in config.cameras.items()}
    return URBimanualRobot(config, cameras, calibration, factory, clock, operator)


def recording_meta(robot: URBimanualRobot, config_path: str | os.PathLike, **extra) -> dict:
    """The metadata of an episode file recorded on the cell (``buds run-real --record``, ``buds teleop``): besides
    the config, every camera's calibration (all are mounted on the world) and the stabilizer arm. ``buds annotate
    --episodes`` carries both into the restab set, where f^r's point crops need them. Call after ``connect``."""
    from buds.data.restab import restab_source_meta

    calibration = {name: robot.camera(name).to_dict() for name in robot.cameras}
    return restab_source_meta("real", calibration, robot.stab, config=str(config_path), **extra)


def run(
    args: RunRealConfig,
    ask: Callable[[str], bool] = lambda item: False,
    operator: Operator | None = None,
    say: Callable[[str], None] = print,
) -> RealEpisode:
    """Checklist, connect, one episode of Algorithm 1, both arms stopped; writes ``out/episode.json``.

    Raises:
        ConfigError / SafetyError: bad config, checklist not passed, the cell could not start.
    """
    config = load_config(args.config)
    calibration = read_calibration(config.calibration)
    for line in (lines := run_checklist(config, calibration, ask, dry_run=args.dry_run)):
        say(line)
    components = load_components(config)
    clock = SimulatedClock() if args.clock == "simulated" else SystemClock()
    robot = build_robot(config, args.dry_run, clock, operator or NoOperator())
    try:
        robot.connect()
    except BaseException:
        robot.stop()
        raise
    writer = None
    if args.record is not None:
        from buds.data.episodes import EpisodeWriter

        writer = EpisodeWriter(args.record, env_meta=recording_meta(robot, args.config, dry_run=args.dry_run))
        robot.recorder = writer
    episode = run_episode(robot, components)
    if writer is not None and writer.pending_steps:
        writer.end_episode({"final_state": episode.log.final_state, "reason": episode.log.reason})
    os.makedirs(args.out, exist_ok=True)
    record = {
        "dry_run": args.dry_run,
        "checklist": lines,
        "safety_stop": episode.safety_stop,
        "held_steps": episode.held_steps,
        "reconnects": episode.reconnects,
        "config": config.to_dict(),
        "log": episode.log.to_dict(),
    }
    (Path(args.out) / "episode.json").write_text(json.dumps(record, indent=1, default=str))
    return episode
