"""Every training kind runs end to end on tiny synthetic data; checkpoints reload; seeds and resume hold."""

import json

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from buds.cli.main import main
from buds.data.synthetic import write_episodes, write_keypoint_set, write_restab_set
from buds.errors import CheckpointError, ConfigError, UnknownNameError
from buds.policy.bc_rnn import BCRNNPolicy
from buds.training import load_model, preset_config, run
from buds.training.config import config_from_json

SIZE = (64, 48)
TINY_BC = dict(image_size=SIZE, rnn_hidden=32, seq_len=4, batch_size=4, steps_per_epoch=2)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("data")
    return {
        "keypoint": write_keypoint_set(d / "kp.hdf5", n=8, size=SIZE),
        "restab": write_restab_set(d / "rs.hdf5", episodes=4, steps=4, size=SIZE),
        "acting": write_episodes(d / "ep.hdf5", episodes=4, steps=5, size=SIZE),
        "monolithic": write_episodes(d / "ep14.hdf5", episodes=4, steps=5, size=SIZE, action_dim=14),
    }


def _config(kind, files, out, **kw):
    data = files[kind] if kind in files else files["keypoint"] if kind == "grasp" else files["acting"]
    extra = TINY_BC if kind in ("acting", "bc-stabilizer", "monolithic") else dict(image_size=SIZE, augment_factor=1)
    kw = {"epochs": 1, "progress": False, "valid_fraction": 0.25, **extra, **kw}
    return preset_config(kind, "quick", data=str(data), out=str(out), **kw)


def test_keypoint_run_writes_folder_and_reloads(files, tmp_path):
    result = run(_config("keypoint", files, tmp_path, epochs=2))
    names = {p.name for p in tmp_path.iterdir()}
    assert {"model.safetensors", "config.json", "metrics.csv", "metrics.json", "resume.safetensors"} <= names
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert {"median_px_error", "median_world_error_m", "in_region_rate"} <= set(metrics)
    assert len((tmp_path / "metrics.csv").read_text().splitlines()) == 3
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["model"]["image_size"] == list(SIZE) and meta["train"]["kind"] == "keypoint"
    assert meta["code_version"].startswith("0.")
    model, config = load_model(tmp_path)
    assert config.kind == "keypoint" and config.epochs == 2
    assert not model.training
    x = torch.rand(2, 3, SIZE[1], SIZE[0], generator=torch.Generator().manual_seed(0)) * 255
    assert torch.equal(model(x), result.model(x))


@pytest.mark.parametrize("kind", ["grasp", "restab", "acting", "bc-stabilizer", "monolithic"])
def test_every_kind_trains_and_reloads(kind, files, tmp_path):
    result = run(_config(kind, files, tmp_path))
    model, config = load_model(tmp_path)
    assert config.kind == kind
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    if kind == "restab":
        assert {"f1", "precision", "recall", "accuracy", "threshold"} <= set(metrics)
        x = torch.rand(2, 2, 3, SIZE[1], SIZE[0]) * 255
        assert torch.equal(model(x), result.model(x))
        assert float(model.threshold) == pytest.approx(metrics["threshold"]), "the checkpoint carries f^r's threshold"
    elif kind != "grasp":
        assert "action_mse" in metrics
        assert model.config.action_dim == (14 if kind == "monolithic" else 3)
        head = "deterministic" if kind == "acting" else "gmm"
        assert model.config.head == head and model.config.num_modes == (2 if kind == "bc-stabilizer" else 5)
        assert torch.equal(model.action_max, result.model.action_max)
        obs = {
            "overhead_rgb": np.zeros((48, 64, 3), np.uint8),
            "wrist_rgb": np.zeros((48, 64, 3), np.uint8),
            "ee_pose": np.zeros(3, np.float32),
            "tcp_offset": np.zeros(3, np.float32),
        }
        loaded, trained = BCRNNPolicy(model), BCRNNPolicy(result.model)
        loaded.reset()
        trained.reset()
        np.testing.assert_array_equal(loaded.act(obs), trained.act(obs))


def test_restab_threshold_is_the_f1_best_and_the_highest_on_ties():
    from buds.training.restab import best_threshold

    labels = np.array([0, 0, 0, 1, 1, 1])
    threshold, f1 = best_threshold(np.array([0.1, 0.3, 0.6, 0.7, 0.8, 0.9]), labels)
    assert f1 == 1.0 and threshold == pytest.approx(0.7)  # every threshold in (0.6, 0.7] separates: the highest
    threshold, f1 = best_threshold(np.array([0.1, 0.2, 0.6, 0.4, 0.7, 0.9]), labels)
    assert threshold == pytest.approx(0.4) and f1 == pytest.approx(6 / 7)  # (0.2, 0.4] ties; 0.4 is kept


def test_restab_fire_threshold_is_the_highest_that_fires_in_every_rollout():
    from buds.training.restab import fire_threshold

    # Two rollouts: 0s, then 1s; rollout 2's 1s are less sure, and one sure frame alone does not fire.
    episodes = np.array([1] * 6 + [2] * 6)
    steps = np.array([0, 1, 2, 3, 4, 5] * 2)
    labels = np.array([0, 0, 1, 1, 1, 1] * 2)
    probs = np.array([0.1, 0.5, 0.97, 0.96, 0.95, 0.99, 0.1, 0.6, 0.99, 0.72, 0.71, 0.8])
    assert fire_threshold(probs, labels, episodes, steps, consecutive=3) == pytest.approx(0.7)
    assert fire_threshold(probs, labels, episodes, steps, consecutive=1) == pytest.approx(0.975)  # 0.99 in each
    assert fire_threshold(probs[:6], labels[:6], episodes[:6], steps[:6], 3) == pytest.approx(0.95)
    gap = steps.copy()
    gap[[3, 9]] = [7, 7]  # rollout 2's 1s at steps 2, 4, 5, 7: never 3 successive steps, at any threshold
    assert fire_threshold(probs, labels, episodes, gap, consecutive=3) is None
    assert fire_threshold(np.zeros(4), np.array([0, 1, 1, 1]), np.ones(4), np.arange(4), 3) is None


def test_restab_calibrate_rewrites_the_threshold_and_keeps_the_weights(files, tmp_path):
    from buds.training.checkpoint import save_checkpoint
    from buds.training.restab import calibrate

    run(_config("restab", files, tmp_path))
    stored = json.loads((tmp_path / "metrics.json").read_text())["threshold"]
    model, config = load_model(tmp_path)
    weights = {k: v.clone() for k, v in model.state_dict().items() if k != "threshold"}
    model.threshold.fill_(0.123)  # as if chosen by an older rule
    save_checkpoint(tmp_path, model, config)
    assert calibrate(tmp_path)["threshold"] == pytest.approx(stored)  # the same rule on the same weights
    again, _ = load_model(tmp_path)
    assert float(again.threshold) == pytest.approx(stored)
    assert all(torch.equal(v, again.state_dict()[k]) for k, v in weights.items())
    assert json.loads((tmp_path / "metrics.json").read_text())["threshold"] == pytest.approx(stored)


def test_cosine_schedule_decays_to_zero_after_warmup_and_constant_stays():
    from buds.training.loop import learning_rate

    assert learning_rate(0, 1e-3, 10, 110, "cosine") == pytest.approx(1e-4)  # warm-up first
    assert learning_rate(10, 1e-3, 10, 110, "cosine") == pytest.approx(1e-3)
    assert learning_rate(60, 1e-3, 10, 110, "cosine") == pytest.approx(5e-4)
    assert learning_rate(110, 1e-3, 10, 110, "cosine") == pytest.approx(0.0, abs=1e-12)
    assert learning_rate(60, 1e-3, 10, 110, "constant") == 1e-3
    with pytest.raises(ConfigError, match="lr_schedule"):
        preset_config("restab", "quick", data="x", out="y", lr_schedule="step")


def test_same_seed_same_weights_and_resume(files, tmp_path):
    a = run(_config("restab", files, tmp_path / "a", epochs=2, seed=3))
    b = run(_config("restab", files, tmp_path / "b", epochs=2, seed=3))
    run(_config("restab", files, tmp_path / "c", epochs=1, seed=4))
    wa, wb, wc = (load_file(str(tmp_path / n / "model.safetensors")) for n in "abc")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    # one epoch, then resume to two: same weights as two epochs straight
    run(_config("restab", files, tmp_path / "r", epochs=1, seed=3))
    r = run(_config("restab", files, tmp_path / "r", epochs=2, seed=3, resume=True))
    wr = load_file(str(tmp_path / "r" / "model.safetensors"))
    assert all(torch.allclose(wa[k].float(), wr[k].float(), atol=1e-5) for k in wa)
    assert len((tmp_path / "r" / "metrics.csv").read_text().splitlines()) == 3
    assert r.metrics == a.metrics or set(r.metrics) == set(a.metrics)
    assert b.metrics == a.metrics


def test_load_model_errors(files, tmp_path):
    with pytest.raises(CheckpointError, match="config.json"):
        load_model(tmp_path)
    run(_config("grasp", files, tmp_path))
    meta = json.loads((tmp_path / "config.json").read_text())
    meta["model"]["depth"] = 34
    (tmp_path / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="does not match"):
        load_model(tmp_path)
    (tmp_path / "model.safetensors").unlink()
    with pytest.raises(CheckpointError, match="model.safetensors"):
        load_model(tmp_path)


def test_presets_and_config_validation(tmp_path):
    paper = preset_config("keypoint", "paper", data="x", out="y")
    assert (paper.depth, paper.image_size, paper.lr, paper.weight_decay, paper.epochs) == (
        34,
        (640, 480),
        1e-4,
        1e-4,
        25,
    )
    assert paper.augment_factor == 10 and preset_config("restab", "paper", data="x", out="y").augment_factor == 2
    bc = preset_config("acting", "paper", data="x", out="y")
    assert (bc.batch_size, bc.seq_len, bc.rnn_hidden, bc.lr, bc.weight_decay) == (100, 20, 1000, 1e-4, 0.0)
    assert preset_config("bc-stabilizer", "paper", data="x", out="y").num_modes == 2
    assert config_from_json(bc.to_json()) == bc
    with pytest.raises(ConfigError, match="epochs=0"):
        preset_config("acting", "quick", data="x", out="y", epochs=0)
    with pytest.raises(UnknownNameError, match="quick, paper|paper, quick"):
        preset_config("acting", "fast", data="x", out="y")
    with pytest.raises(ConfigError, match="depth"):
        preset_config("keypoint", "quick", data="x", out="y", depth=50)
    # quick: the best validated epoch; f^k on half the decoder, f^g on the full one (the half lost easy objects)
    for kind, decoder in (("keypoint", (128, 64, 32, 16)), ("grasp", (256, 128, 64, 32))):
        quick = preset_config(kind, "quick", data="x", out="y")
        assert (quick.decoder_channels, quick.keep_best) == (decoder, "valid_loss")
        assert preset_config(kind, "paper", data="x", out="y").decoder_channels == (256, 128, 64, 32)
    with pytest.raises(ConfigError, match="decoder_channels"):
        preset_config("keypoint", "quick", data="x", out="y", decoder_channels=(64, 32, 0, 8))


def test_cli_train(files, tmp_path):
    args = [
        "train",
        "restab",
        "--data",
        str(files["restab"]),
        "--preset",
        "quick",
        "--out",
        str(tmp_path),
        "--epochs",
        "1",
        "--batch-size",
        "8",
        "--no-progress",
    ]
    assert main(args) == 0
    assert (tmp_path / "model.safetensors").exists()
    assert main(["train", "restab", "--data", str(tmp_path / "missing.hdf5"), "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize(
    "task, flag, colour",
    [
        ("pepper_grinder", [], "paper"),
        ("pepper_grinder", ["--colour-augment", "strong"], "strong"),
        ("marker_cap", [], "strong"),
    ],
)
def test_cli_train_keypoint_takes_the_colour_augmentation_of_the_datas_task(tmp_path, capsys, task, flag, colour):
    data = write_keypoint_set(tmp_path / "kp.hdf5", n=4, size=SIZE, task=task)
    out = tmp_path / "run"
    args = ["train", "keypoint", "--data", str(data), "--out", str(out), "--epochs", "1", "--no-progress", *flag]
    assert main(args) == 0
    train = json.loads((out / "config.json").read_text())["train"]
    assert train["colour_augment"] == colour
    # Pepper Grinder's own schedule, kept when the colour flag overrides its colour augmentation
    assert train["lr_schedule"] == ("cosine" if task == "pepper_grinder" else "constant")
    said = capsys.readouterr().out
    assert ("pepper_grinder sets colour_augment=paper, lr_schedule=cosine" in said) == (colour == "paper")
    assert ("pepper_grinder sets lr_schedule=cosine" in said) == (flag != [])


def test_jacket_zips_grasp_model_trains_with_negatives_and_other_tasks_keep_the_preset(tmp_path, capsys):
    from buds.training.config import task_overrides

    assert task_overrides("grasp", "jacket_zip") == {"colour_augment": "strong_negative"}
    assert task_overrides("grasp", "marker_cap") == task_overrides("keypoint", "jacket_zip") == {}
    data = write_keypoint_set(tmp_path / "grasp.hdf5", n=4, size=SIZE, task="jacket_zip")
    out = tmp_path / "run"
    args = ["train", "grasp", "--data", str(data), "--out", str(out), "--epochs", "1", "--no-progress"]
    assert main(args) == 0
    assert json.loads((out / "config.json").read_text())["train"]["colour_augment"] == "strong_negative"
    assert "jacket_zip sets colour_augment=strong_negative" in capsys.readouterr().out


def test_a_refined_keypoint_run_trains_a_fine_model_on_crops_and_loads_coarse_to_fine(files, tmp_path):
    from buds.models.heatmap import RefinedPointNet
    from buds.policy.learned import load_point_model

    # Stored at twice the coarse input's width: the fine model sees the stored pixels.
    large = {**files, "keypoint": write_keypoint_set(tmp_path / "kp_large.hdf5", n=8, size=(128, 96))}
    out = tmp_path / "run"
    thin = (32, 16, 8, 8)  # the decoder's channels reach both stages and their reloads
    result = run(_config("keypoint", large, out, epochs=1, refine_crop=32, refine_jitter_px=4.0, decoder_channels=thin))
    assert (out / "refine" / "model.safetensors").exists() and (out / "refine" / "metrics.json").exists()
    fine, fine_config = load_model(out / "refine")
    assert fine.config.image_size == (32, 32) and fine.config.sigma_px == 2.0 and fine_config.refine_crop == 0
    assert fine.config.decoder_channels == load_model(out)[0].config.decoder_channels == thin
    assert fine.up[-1].conv[0].out_channels == 8 and fine_config.keep_best == ""  # the crops have no validation set
    assert {"median_px_error", "coarse_median_px_error"} <= set(result.metrics)
    point = load_point_model(out, "overhead")
    assert isinstance(point.net, RefinedPointNet)
    image = np.zeros((96, 128, 3), np.uint8)
    uv = point.predict({"overhead_rgb": image}).px
    assert uv.shape == (2,) and np.isfinite(uv).all()
    assert point.net.max_shift_px == pytest.approx(4.0 * 2**0.5)  # from the fine run's refine_jitter_px
    # At the stored size the coarse model already sees every pixel: no fine model.
    run(_config("keypoint", files, tmp_path / "plain", epochs=1, refine_crop=32))
    assert not (tmp_path / "plain" / "refine").exists()


def test_coarse_to_fine_adds_the_fine_peak_to_the_crop_origin_and_crops_repeat_the_edge():
    from types import SimpleNamespace

    from buds.models.heatmap import RefinedPointNet, crop_images, crop_origins

    class Fixed:
        def __init__(self, uv, size=(8, 8)):
            self.uv, self.config = np.asarray(uv, np.float32), SimpleNamespace(image_size=size)
            self.seen = None

        def predict(self, images):
            self.seen = images
            return np.repeat(self.uv[None], len(images), 0)

    coarse, fine = Fixed([2.2, 30.0]), Fixed([1.5, 6.25])
    images = np.arange(40 * 50 * 3, dtype=np.uint32).reshape(1, 40, 50, 3).astype(np.uint8)
    uv = RefinedPointNet(coarse, fine).predict(images)
    origin = crop_origins(np.array([[2.2, 30.0]]), 8)[0]
    assert origin.tolist() == [-2, 26]
    assert np.allclose(uv[0], origin + [1.5, 6.25])
    assert fine.seen.shape == (1, 8, 8, 3)
    crop = crop_images(images, [origin], 8)[0]
    assert (crop[:, 0] == images[0, 26:34, 0]).all() and (crop[:, 2] == images[0, 26:34, 0]).all()  # edge repeated
    assert (crop[:, 5] == images[0, 26:34, 3]).all()
    # A fine point beyond its training jitter (√2 · 2 px from the coarse one) is refused: the coarse one is kept.
    near = RefinedPointNet(coarse, Fixed([4.0 + 1.5, 4.0 + 1.5]), jitter_px=2.0).predict(images)
    assert np.allclose(near[0], origin + [5.5, 5.5])  # 2.0 px from the coarse point (2.2, 30.0)
    far = RefinedPointNet(coarse, Fixed([4.0 + 4.0, 4.0]), jitter_px=2.0).predict(images)
    assert np.allclose(far[0], [2.2, 30.0])
    lost = RefinedPointNet(coarse, Fixed([np.nan, np.nan]), jitter_px=2.0).predict(images)
    assert np.isnan(lost).all()  # no fine peak stays no point, for the runtime to refuse


def test_weights_written_before_a_config_field_existed_still_load_and_an_edited_architecture_does_not():
    """The architecture stored in the weights' header lacks a field added later (``HeatmapConfig.sigma``): it
    loads while the field holds its default; any other difference is refused."""
    import dataclasses as dc

    from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
    from buds.training.checkpoint import _same_arch

    def stored(config):
        d = dc.asdict(config)
        d.pop("sigma")
        return json.dumps(d, sort_keys=True)

    old = stored(HeatmapConfig(depth=18, image_size=(64, 48)))
    assert _same_arch(old, KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48))))
    assert not _same_arch(old, KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48), sigma=2.0)))
    assert not _same_arch(old, KeypointHeatmapNet(HeatmapConfig(depth=34, image_size=(64, 48))))
    assert not _same_arch("not json", KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(64, 48))))


def _fit_tiny(tmp_path, valid_losses, **config):
    """``fit`` a one-weight model on two items under the ``TrainConfig`` fields ``config``; each validation
    returns the next of ``valid_losses``. Returns (the result, the weights at each validation)."""
    import dataclasses

    from buds.training.config import TrainConfig
    from buds.training.loop import fit

    @dataclasses.dataclass
    class Arch:
        size: int = 1

    class Tiny(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.config = Arch()
            self.w = torch.nn.Linear(1, 1)

    losses, snapshots = iter(valid_losses), []

    def evaluate(m):
        snapshots.append({k: v.clone() for k, v in m.state_dict().items()})
        return {"valid_loss": next(losses)}

    config = TrainConfig(
        kind="restab", data="unused", out=str(tmp_path), batch_size=1, lr=0.1, progress=False, **config
    )
    result = fit(
        Tiny(),
        [{"x": torch.ones(1)}, {"x": 2 * torch.ones(1)}],
        lambda m, b: (m.w(b["x"]) ** 2).mean(),
        evaluate,
        config,
        lambda b, device, g: b,
    )
    return result, snapshots


@pytest.mark.parametrize("keep_best, kept", [("valid_loss", 2), ("", 3)])
def test_keep_best_saves_and_returns_the_epoch_with_the_lowest_validation_metric(tmp_path, keep_best, kept):
    result, snapshots = _fit_tiny(tmp_path, [0.5, 0.2, 0.9], epochs=3, keep_best=keep_best)
    want = snapshots[kept - 1]
    assert not torch.equal(snapshots[1]["w.weight"], snapshots[2]["w.weight"])  # the epochs differ
    saved = load_file(str(tmp_path / "model.safetensors"))
    assert all(torch.equal(saved[k], want[k]) for k in want)
    assert all(torch.equal(v, want[k]) for k, v in result.model.state_dict().items())
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["valid_loss"] == pytest.approx([0.5, 0.2, 0.9][kept - 1])
    assert metrics.get("kept_epoch") == (kept if keep_best else None)


def test_valid_every_validates_every_nth_epoch_and_the_last_and_keeps_the_best_validated_one(tmp_path):
    import csv

    _, snapshots = _fit_tiny(tmp_path, [0.3, 0.1, 0.4], epochs=5, keep_best="valid_loss", valid_every=2)
    assert len(snapshots) == 3  # epochs 2, 4 and 5
    rows = list(csv.DictReader((tmp_path / "metrics.csv").open()))
    assert [r["epoch"] for r in rows] == ["1", "2", "3", "4", "5"]
    assert [r["valid_loss"] for r in rows] == ["", "0.3", "", "0.1", "0.4"]
    saved = load_file(str(tmp_path / "model.safetensors"))
    assert all(torch.equal(saved[k], snapshots[1][k]) for k in saved)  # epoch 4: the lowest validated loss
    assert json.loads((tmp_path / "metrics.json").read_text())["kept_epoch"] == 4


def test_valid_every_must_be_positive():
    with pytest.raises(ConfigError, match="valid_every"):
        preset_config("acting", "quick", data="d.hdf5", out="o", valid_every=0)


def test_a_crop_is_one_more_image_input_cut_from_the_stored_camera_image_in_training_and_at_run_time(files, tmp_path):
    from buds.models.image import to_tensor, view_images

    crop = ("wrist_crop", "wrist", 0.25, 0.5, 0.75, 1.0)
    run(_config("acting", files, tmp_path, crops=(crop,)))
    model, config = load_model(tmp_path)
    assert config.crops == (crop,)
    assert model.config.cameras == ("overhead", "wrist", "wrist_crop") and model.config.crops == (crop,)
    rng = np.random.default_rng(0)
    obs = {
        "overhead_rgb": rng.integers(0, 255, (48, 64, 3), np.uint8),
        "wrist_rgb": rng.integers(0, 255, (48, 64, 3), np.uint8),
        "ee_pose": np.zeros(3, np.float32),
        "tcp_offset": np.zeros(3, np.float32),
    }
    assert np.array_equal(view_images(obs, "wrist_crop", (crop,)), obs["wrist_rgb"][24:48, 16:48])
    policy = BCRNNPolicy(model)
    assert policy.cameras == ("overhead", "wrist")  # what the robot must render: a crop's camera, not the crop
    policy.reset()
    action = policy.act(obs)
    assert action.shape == (3,) and np.all(np.isfinite(action))
    # At run time the crop's encoder sees exactly the crop of the wrist image, resized to the policy's size.
    seen = []
    hook = model.encoders["wrist_crop"].register_forward_hook(lambda m, inputs, out: seen.append(inputs[0]))
    policy.reset()
    policy.act(obs)
    hook.remove()
    assert torch.allclose(seen[0], to_tensor(obs["wrist_rgb"][24:48, 16:48], SIZE))


@pytest.mark.parametrize(
    "crop, match",
    [
        (("c", "wrist", 0.5, 0.0, 0.5, 1.0), "u0 < u1"),
        (("c", "wrist", 0.0, 0.0, 1.0, 1.5), "v1 <= 1"),
        (("c", "wrist", 0.0, 0.0), "need \\(name, camera"),
        (("", "wrist", 0.0, 0.0, 1.0, 1.0), "non-empty"),
    ],
)
def test_a_bad_crop_is_refused_with_what_is_wrong(crop, match):
    with pytest.raises(ConfigError, match=match):
        preset_config("acting", "quick", data="d.hdf5", out="o", crops=(crop,))


def test_a_crop_of_a_camera_the_policy_does_not_read_is_refused(files, tmp_path):
    with pytest.raises(ConfigError, match="does not read"):
        run(_config("acting", files, tmp_path, crops=(("c", "side", 0.0, 0.0, 0.5, 0.5),)))


def test_cli_train_acting_takes_the_crops_of_the_datas_task(tmp_path, capsys, monkeypatch):
    import h5py

    from buds.sim.tasks.marker_cap import MarkerCap

    crop = ("wrist_crop", "wrist", 0.25, 0.25, 0.75, 0.75)
    monkeypatch.setattr(MarkerCap, "acting_crops", (crop,))
    data = write_episodes(tmp_path / "ep.hdf5", episodes=3, steps=4, size=SIZE)
    with h5py.File(data, "a") as f:
        f["data"].attrs["env_args"] = json.dumps({"env_name": "buds/marker_cap", "task": "marker_cap"})
    out = tmp_path / "run"
    args = ["train", "acting", "--data", str(data), "--out", str(out), "--epochs", "1", "--batch-size", "2"]
    assert main([*args, "--no-progress"]) == 0
    assert json.loads((out / "config.json").read_text())["train"]["crops"] == [list(crop)]
    assert "marker_cap sets crops=" in capsys.readouterr().out
    assert main([*args, "--no-progress", "--policy", "chunk", "--out", str(tmp_path / "chunk")]) == 0  # no crops


def test_fine_proprio_feeds_tanh_of_the_named_key_beside_its_z_score_in_training_and_at_run_time(files, tmp_path):
    run(_config("acting", files, tmp_path, fine_proprio=(("tcp_offset", 0.005),)))
    model, config = load_model(tmp_path)
    assert config.fine_proprio == (("tcp_offset", 0.005),)
    # ee_pose (3-D in the synthetic data) comes first, so tcp_offset is entries 3:6 of the proprio vector.
    assert model.config.proprio_keys == ("ee_pose", "tcp_offset") and model.config.fine_inputs == ((3, 6, 0.005),)
    seen = []
    hook = model.rnn.register_forward_hook(lambda m, inputs, out: seen.append(inputs[0]))
    obs = {
        "overhead_rgb": np.zeros((48, 64, 3), np.uint8),
        "wrist_rgb": np.zeros((48, 64, 3), np.uint8),
        "ee_pose": np.zeros(3, np.float32),
        "tcp_offset": np.array([0.0025, -0.5, 0.0], np.float32),
    }
    policy = BCRNNPolicy(model)
    policy.reset()
    assert np.all(np.isfinite(policy.act(obs)))
    hook.remove()
    # The LSTM's last three inputs are tanh(offset / 5 mm): 2.5 mm -> tanh(0.5), half a metre saturates.
    assert torch.allclose(seen[0][0, 0, -3:], torch.tensor([np.tanh(0.5), -1.0, 0.0], dtype=torch.float32), atol=1e-6)
    assert seen[0].shape[-1] == model.rnn.input_size == 2 * 64 + 6 + 3


def test_fine_proprio_of_a_key_the_policy_does_not_read_or_without_a_positive_scale_is_refused(files, tmp_path):
    with pytest.raises(ConfigError, match="not among the policy's proprio keys"):
        run(_config("acting", files, tmp_path, fine_proprio=(("side_offset", 0.005),)))
    with pytest.raises(ConfigError, match="must be > 0"):
        preset_config("acting", "quick", data="d.hdf5", out="o", fine_proprio=(("tcp_offset", 0.0),))
    with pytest.raises(ConfigError, match="give \\(\\(key, scale\\)"):
        preset_config("acting", "quick", data="d.hdf5", out="o", fine_proprio=("tcp_offset",))
    with pytest.raises(ConfigError, match="policy chunk takes no fine_proprio"):
        chunk = preset_config(
            "acting",
            "quick",
            data=str(files["acting"]),
            out=str(tmp_path),
            policy="chunk",
            progress=False,
            fine_proprio=(("tcp_offset", 0.005),),
        )
        run(chunk)


def test_cli_fine_proprio_reaches_the_policy_config_and_bad_values_are_usage_errors(
    files, tmp_path, monkeypatch, capsys
):
    import buds.training

    seen = []
    monkeypatch.setattr(buds.training, "run", lambda config: seen.append(config) or type("R", (), {"metrics": {}})())
    base = ["train", "acting", "--data", str(files["acting"]), "--out", str(tmp_path / "a"), "--no-progress"]
    assert main([*base, "--fine-proprio", "tcp_offset:0.005,ee_pose:0.02"]) == 0
    assert seen[-1].fine_proprio == (("tcp_offset", 0.005), ("ee_pose", 0.02))
    assert main(base) == 0 and seen[-1].fine_proprio == ()  # off by default
    for bad in ("tcp_offset", "tcp_offset:0", "tcp_offset:-1", ":0.005", "tcp_offset:mm"):
        assert main([*base, "--fine-proprio", bad]) == 2
        assert "KEY:SCALE" in capsys.readouterr().err
    kp = ["train", "keypoint", "--data", str(files["keypoint"]), "--out", str(tmp_path / "k"), "--no-progress"]
    assert main([*kp, "--fine-proprio", "tcp_offset:0.005"]) == 2  # not a policy: a clear error, nothing trained
    assert "--fine-proprio is for the policies" in capsys.readouterr().err and len(seen) == 2


def test_restab_with_a_point_crop_trains_reloads_and_reads_the_pose_at_run_time(tmp_path):
    from buds.errors import DatasetError
    from buds.policy.learned import load_restab

    with_pose = write_restab_set(tmp_path / "pose.hdf5", episodes=4, steps=4, size=SIZE, pose=True)
    crop = (("side", 0.5, 0.5),)
    result = run(_config("restab", {"restab": with_pose}, tmp_path / "fr", point_crops=crop))
    model, _ = load_model(tmp_path / "fr")
    assert model.config.inputs == ("overhead", "side", "side_at_stabilizer")
    assert dict(model.config.calibration)["side"]["width"] == SIZE[0]
    restab = load_restab(tmp_path / "fr")
    obs = {"overhead_rgb": np.zeros((48, 64, 3), np.uint8), "side_rgb": np.zeros((48, 64, 3), np.uint8)}
    obs["ee_pose"] = np.array([0.1, 0, 1.0] + [0] * 11, np.float32)
    assert restab.probability(obs) == pytest.approx(result.model.predict(obs_images(obs), obs["ee_pose"]), abs=1e-6)
    without = write_restab_set(tmp_path / "old.hdf5", episodes=4, steps=4, size=SIZE)  # a set from before
    with pytest.raises(DatasetError, match="collect it again"):
        run(_config("restab", {"restab": without}, tmp_path / "fr2", point_crops=crop))


def obs_images(obs):
    return {c: obs[f"{c}_rgb"] for c in ("overhead", "side")}


def test_cli_point_crop_and_the_tasks_crop_reach_the_restab_config(files, tmp_path, monkeypatch, capsys):
    import h5py

    import buds.training
    from buds.sim.tasks.cut_vegetable import CutVegetable

    seen = []
    monkeypatch.setattr(buds.training, "run", lambda config: seen.append(config) or type("R", (), {"metrics": {}})())
    monkeypatch.setattr(CutVegetable, "restab_point_crops", (("side", 0.3, 0.3),))
    data = write_restab_set(tmp_path / "rs.hdf5", episodes=2, steps=2, size=SIZE, pose=True)
    with h5py.File(data, "a") as f:
        f["data"].attrs["env_args"] = json.dumps({"env_name": "buds/cut_vegetable", "task": "cut_vegetable"})
    base = ["train", "restab", "--data", str(data), "--out", str(tmp_path / "r"), "--no-progress"]
    assert main(base) == 0 and seen[-1].point_crops == (("side", 0.3, 0.3),)  # the task's
    assert "cut_vegetable sets point_crops=" in capsys.readouterr().out
    assert main([*base, "--point-crop", "side:0.5:0.4"]) == 0 and seen[-1].point_crops == (("side", 0.5, 0.4),)
    assert main([*base, "--point-crop", "none"]) == 0 and seen[-1].point_crops == ()
    assert main([*base, "--preset", "paper"]) == 0 and seen[-1].point_crops == ()  # the paper's f^r reads none
    for bad in ("side", "side:0:0.3", "side:0.3:1.5", ":0.3:0.3", "side:a:b"):
        assert main([*base, "--point-crop", bad]) == 2
        assert "CAMERA:W:H" in capsys.readouterr().err
    acting = ["train", "acting", "--data", str(files["acting"]), "--out", str(tmp_path / "a"), "--no-progress"]
    assert main([*acting, "--point-crop", "side:0.3:0.3"]) == 2
    assert "--point-crop is for the restabilizing classifier" in capsys.readouterr().err and len(seen) == 4
