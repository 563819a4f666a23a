"""``buds run-real --dry-run``: one whole episode of Algorithm 1 from recorded frames, through the command line,
with models loaded from ``buds train``-style run folders (untrained here: the loop, not the models, is tested)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from buds.cli.main import main
from buds.real.calibration_file import CameraCalibration, now_iso, write_calibration
from buds.real.config import RealConfig
from buds.real.recorded import write_camera_json, write_frame

from .cell import overhead_T

W, H = 64, 48
K = np.array([[150.0, 0, W / 2], [0, 150.0, H / 2], [0, 0, 1]])  # every pixel sees the table inside both boxes


def _models(root):
    from buds.models.bc_rnn import BCRNN, BCRNNConfig
    from buds.models.classifier import ClassifierConfig, RestabClassifier
    from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
    from buds.training.checkpoint import save_checkpoint
    from buds.training.config import preset_config

    torch.manual_seed(0)
    acting = BCRNN(
        BCRNNConfig(
            cameras=("overhead",),
            proprio_keys=("ee_pose",),
            proprio_dim=14,
            action_dim=3,
            image_size=(W, H),
            rnn_hidden=16,
            rnn_layers=1,
            seq_len=5,
            num_modes=2,
            encoder_width=0.25,
        )
    )
    # the normaliser of a policy trained on 1 mm teleoperation steps
    acting.action_min.fill_(-0.001)
    acting.action_max.fill_(0.001)
    parts = {
        "keypoint": ("keypoint", KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(W, H)))),
        "restab": (
            "restab",
            RestabClassifier(ClassifierConfig(depth=18, width=0.25, cameras=("overhead",), image_size=(W, H))),
        ),
        "acting": ("acting", acting),
    }
    for folder, (kind, model) in parts.items():
        out = root / folder
        save_checkpoint(out, model.eval(), preset_config(kind, "quick", data="synthetic.hdf5", out=str(out)))


@pytest.fixture(scope="module")
def models_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    _models(root)
    return root


@pytest.fixture
def dry_run_config(tmp_path, models_dir):
    frames = tmp_path / "frames"
    write_camera_json(frames, "overhead", K, W, H, fps=10.0)
    rng = np.random.default_rng(0)
    for i in range(10):
        write_frame(
            frames, "overhead", i, rng.integers(0, 255, (H, W, 3), dtype=np.uint8), np.full((H, W), 0.95, np.float32)
        )
    write_calibration(
        tmp_path / "calibration.json",
        "overhead",
        CameraCalibration(overhead_T(), overhead_T(), "left", "test", now_iso()),
    )
    raw = RealConfig().to_dict()
    raw.update(
        models=str(models_dir),
        recorded_frames="frames",
        calibration="calibration.json",
        budget_steps=150,
        actor_holds_tool=True,
    )
    raw["cameras"]["overhead"].update(width=W, height=H)
    path = tmp_path / "real.json"
    path.write_text(json.dumps(raw))
    return path


def test_dry_run_runs_a_whole_episode_of_algorithm_1(dry_run_config, tmp_path, capsys):
    out = tmp_path / "out"
    record = tmp_path / "rollouts.hdf5"
    argv = ["run-real", "--config", str(dry_run_config), "--dry-run", "--clock", "simulated", "--out", str(out)]
    rc = main(argv + ["--record", str(record)])
    printed = capsys.readouterr().out
    rollouts = record
    record = json.loads((out / "episode.json").read_text())
    assert rc == 0, (printed, record["safety_stop"], record["log"]["reason"])
    states = [e["state"] for e in record["log"]["events"]]
    # f^k -> hold -> π^a acting (a pre-grasped tool) -> f^r fires (the untrained classifier is unsure, above its
    # 0.5 threshold) -> release, f^k, hold again -> acting ... until the budget ends it (no operator in a dry run)
    for state in ("predict_keypoint", "stabilize", "act", "restabilize"):
        assert state in states, states
    assert states.count("act") >= 6 and record["log"]["restabilizations"] >= 1, states
    assert record["log"]["reason"] == "step budget of 150 exhausted" and record["safety_stop"] == ""
    assert "[dry run]" in printed and "calibrated 0.0 days ago" in printed
    assert "episode ended failed after 150 steps" in printed
    # the acting steps were recorded for labelling the restabilize frame (buds annotate --episodes)
    from buds.data.episodes import read_episodes
    from buds.data.validate import validate

    assert validate(rollouts) == []
    (ep,) = read_episodes(rollouts)
    assert len(ep) == states.count("act") - sum(
        1 for e in record["log"]["events"] if e["state"] == "act" and e["restab"]
    )
    assert ep.obs["overhead_rgb"].shape[1:] == (H, W, 3) and ep.actions.shape[1] == 3
    # with what f^r's point crops read once annotated: the poses, each camera's calibration, the stabilizer arm
    from buds.data.episodes import read_env_meta

    meta = read_env_meta(rollouts)
    assert ep.obs["ee_pose"].shape == (len(ep), 14) and meta["stabilizer_arm"] == "left"
    assert set(meta["calibration"]) == {"overhead"} and meta["calibration"]["overhead"]["width"] == W


def test_old_calibration_is_refused_by_the_checklist(dry_run_config, tmp_path, capsys):
    old = CameraCalibration(overhead_T(), overhead_T(), "left", "test", "2020-01-01T00:00:00+00:00")
    write_calibration(tmp_path / "calibration.json", "overhead", old)
    rc = main(["run-real", "--config", str(dry_run_config), "--dry-run", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "max_calibration_age_days=30" in err and "buds calibrate" in err


def test_print_config_is_a_loadable_config(tmp_path, capsys):
    from buds.real.config import load_config

    assert main(["run-real", "--print-config"]) == 0
    path = tmp_path / "c.json"
    path.write_text(capsys.readouterr().out)
    assert load_config(path).limits.max_frame_age_s == 0.2
