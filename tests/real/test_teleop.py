"""Teleoperated demonstrations with the stabilizer holding: the same session on the simulator and on the real
backend (fake UR cell), scripted input in place of the SpaceMouse / keyboard."""

from __future__ import annotations

import numpy as np
import pytest

from buds.collection.teleop import REQUESTED_KEY, TeleopConfig, TeleopSession, sent_command
from buds.collection.teleop_input import ScriptedInput, TeleopInput, parse_keys
from buds.data.episodes import read_episodes
from buds.data.validate import validate
from buds.errors import SafetyError
from buds.real.pose import pose_to_matrix

from .cell import STAB_POINT, Cell, Point, pixel_of


def _inp(twist=(0, 0, 0, 0, 0, 0), events=()):
    return TeleopInput(np.asarray(twist, float), frozenset(events))


DOWN, FAST_LEFT, NAN = (0, 0, -1, 0, 0, 0), (-2.5, 0, 0, 0, 0, 0), (np.nan, 0, 0, 0, 0, 0)
FINISH, DISCARD, RERECORD = _inp(events={"finish"}), _inp(events={"discard"}), _inp(events={"rerecord"})
SCRIPT = (
    [_inp(DOWN)] * 4
    + [_inp(FAST_LEFT), _inp(NAN), FINISH]  # kept: 5 steps (the NaN request is refused)
    + [_inp(DOWN)] * 3
    + [DISCARD]  # dropped
    + [_inp(DOWN)] * 2
    + [RERECORD]  # dropped, the same start again
    + [_inp(DOWN)] * 3
    + [FINISH]  # kept: 3 steps
)


def _check_file(path, speed, max_step):
    assert validate(path) == []
    eps = read_episodes(path)
    assert [len(e) for e in eps] == [5, 3]
    first = eps[0]
    requested, sent = first.obs[REQUESTED_KEY], first.actions
    np.testing.assert_allclose(requested[0], [0, 0, -speed], atol=1e-7)
    np.testing.assert_allclose(sent[:4], requested[:4], atol=1e-7)
    np.testing.assert_allclose(requested[4], [-2.5 * speed, 0, 0], atol=1e-7)  # requested beyond the limit ...
    np.testing.assert_allclose(sent[4], [-max_step, 0, 0], atol=1e-7)  # ... and clipped when sent
    assert "hold_point" in first.attrs and first.attrs["device"] == "scripted"
    return eps


def test_teleop_on_the_real_backend(tmp_path):
    cell = Cell(tmp_path)
    pose0 = {}

    def start(rerecord):
        pose0.setdefault("tcp", cell.arm("actor").tcp_pose())
        return cell.robot, Point(pixel_of(STAB_POINT))

    config = TeleopConfig(out=tmp_path / "demos.hdf5", episodes=2, speed=0.004, max_step=0.008)
    summary = TeleopSession(start, ScriptedInput(SCRIPT), config).run()
    assert (summary.kept, summary.discarded, summary.rerecorded, summary.refused_steps) == (2, 1, 1, 1)
    eps = _check_file(tmp_path / "demos.hdf5", 0.004, 0.008)
    assert "overhead_rgb" in eps[0].obs and eps[0].obs["proprio"].shape == (5, 14)
    # the stabilizer held the labelled point all along; the actor moved only by what was sent
    stab = cell.robot.arms[cell.config.stabilizer_arm].read().T_world_tcp[:3, 3]
    np.testing.assert_allclose(stab, STAB_POINT, atol=1.5e-3)
    # (the real cell is not reset between episodes: the actor moved by every command sent, dropped ones too)
    actor = cell.robot.arms[cell.config.actor_arm]
    moved = actor.read().T_world_tcp[:3, 3] - (actor.T_world_base @ pose_to_matrix(pose0["tcp"]))[:3, 3]
    np.testing.assert_allclose(moved, [-0.008, 0.0, -(4 + 3 + 2 + 3) * 0.004], atol=1e-4)


def test_teleop_in_simulation(tmp_path):
    import gymnasium as gym

    import buds  # noqa: F401 - registers the environments
    from buds.policy.oracle import OracleStabilizePoint
    from buds.runtime.sim_robot import SimRobot

    env = gym.make("buds/MarkerCap-v0", variant="train").unwrapped
    seeds = iter(range(100))
    state = {"seed": None}

    def start(rerecord):
        if not rerecord or state["seed"] is None:
            state["seed"] = next(seeds)
        obs, _ = env.reset(seed=state["seed"])
        return SimRobot(env, obs), OracleStabilizePoint(env)

    config = TeleopConfig(out=tmp_path / "sim.hdf5", episodes=2, speed=0.01, max_step=0.02)
    try:
        summary = TeleopSession(start, ScriptedInput(SCRIPT), config).run()
    finally:
        env.close()
    assert (summary.kept, summary.discarded, summary.rerecorded, summary.refused_steps) == (2, 1, 1, 1)
    eps = _check_file(tmp_path / "sim.hdf5", 0.01, 0.02)
    assert eps[0].attrs["hold_point"]


def test_sent_command_refuses_non_finite_before_clipping():
    np.testing.assert_allclose(sent_command([0.5, -0.5, 0.001], 0.01), [0.01, -0.01, 0.001])
    with pytest.raises(SafetyError, match="not finite"):
        sent_command([np.nan, 0, 0], 0.01)


def test_keyboard_keys():
    inp = parse_keys("dr\n")
    assert inp.twist.tolist() == [1, 0, 1, 0, 0, 0] and inp.events == {"finish"}
    assert parse_keys("xq").events == {"discard", "quit"}
    assert parse_keys("").twist.tolist() == [0] * 6


def test_teleop_command_on_the_dry_run_cell(tmp_path, monkeypatch, capsys):
    """``buds teleop --config --dry-run``: the command wires the device, the cell and the writer together."""
    import json

    from buds.cli.main import main
    from buds.collection import teleop_input
    from buds.real.calibration_file import CameraCalibration, now_iso, write_calibration
    from buds.real.config import RealConfig

    from .cell import overhead_T, write_frames

    write_frames(tmp_path / "frames")
    write_calibration(
        tmp_path / "calibration.json", "overhead", CameraCalibration(overhead_T(), overhead_T(), "left", "t", now_iso())
    )
    raw = RealConfig().to_dict()
    raw.update(recorded_frames="frames", calibration="calibration.json")
    (tmp_path / "real.json").write_text(json.dumps(raw))
    keys = iter(["f", "f", "f", "\n"])

    class Keys:
        name = "keyboard"

        def __init__(self):
            pass

        def read(self):
            return teleop_input.parse_keys(next(keys, "q"))

    monkeypatch.setattr(teleop_input, "KeyboardInput", Keys)
    px = pixel_of(STAB_POINT)
    argv = ["teleop", "--config", str(tmp_path / "real.json"), "--dry-run", "--out", str(tmp_path / "d.hdf5")]
    argv += ["--episodes", "1", "--hold-pixel", str(px[0]), str(px[1]), "--speed", "0.005"]
    assert main(argv) == 0, capsys.readouterr().err
    assert "kept 1 ([3] steps)" in capsys.readouterr().err
    eps = read_episodes(tmp_path / "d.hdf5")
    np.testing.assert_allclose(eps[0].actions, [[0, 0, -0.005]] * 3, atol=1e-7)
    from buds.data.episodes import read_env_meta

    meta = read_env_meta(tmp_path / "d.hdf5")  # what an annotated restab set needs for f^r's point crops
    assert meta["stabilizer_arm"] == "left" and set(meta["calibration"]) == {"overhead"}
    assert eps[0].obs["ee_pose"].shape == (3, 14)


def test_teleop_command_in_simulation_records_the_static_cameras_calibration(tmp_path, monkeypatch, capsys):
    """``buds teleop --task``: the episode file names the stabilizer arm and the static cameras' calibration at the
    size the images were recorded (what ``buds annotate --episodes`` carries into a restab set)."""
    from buds.cli.main import main
    from buds.collection import teleop_input
    from buds.data.episodes import read_env_meta
    from buds.keys import STATIC_CAMERAS

    keys = iter(["f", "\n"])

    class Keys:
        name = "keyboard"

        def read(self):
            return teleop_input.parse_keys(next(keys, "q"))

    monkeypatch.setattr(teleop_input, "KeyboardInput", Keys)
    out = tmp_path / "sim.hdf5"
    assert main(["teleop", "--task", "marker_cap", "--out", str(out), "--episodes", "1"]) == 0, capsys.readouterr().err
    meta = read_env_meta(out)
    (ep,) = read_episodes(out)
    assert meta["stabilizer_arm"] == "left" and set(meta["calibration"]) == set(STATIC_CAMERAS)
    overhead = meta["calibration"]["overhead"]  # the keypoint camera, rendered larger than the others
    assert (overhead["height"], overhead["width"]) == ep.obs["overhead_rgb"].shape[1:3] == (480, 640)
