"""Trainings side by side (two spawned processes, one torch thread each) give the models one after another gives."""

import json

import pytest
import torch
from safetensors.torch import load_file

from buds.data.synthetic import write_episodes, write_keypoint_set
from buds.pipeline.train_jobs import TrainJob, run_train_jobs, train_job, train_job_shipped, write_shipped

SIZE = (64, 48)


def _jobs(files, out):
    common = dict(epochs=1, progress=False, valid_fraction=0.25, image_size=SIZE)
    return [
        TrainJob(
            "kp",
            "keypoint",
            "quick",
            dict(data=str(files[0]), out=str(out / "kp"), augment_factor=1, **common),
            threads=1,
        ),
        TrainJob(
            "ac",
            "acting",
            "quick",
            dict(
                data=str(files[1]),
                out=str(out / "ac"),
                rnn_hidden=32,
                seq_len=4,
                batch_size=4,
                steps_per_epoch=2,
                **common,
            ),  # fmt: skip
            log=str(out / "ac" / "train.log"),
            threads=1,
        ),
    ]


def test_side_by_side_training_equals_one_after_another(tmp_path):
    files = (
        write_keypoint_set(tmp_path / "kp.hdf5", n=8, size=SIZE),
        write_episodes(tmp_path / "ep.hdf5", episodes=4, steps=5, size=SIZE),
    )
    started, finished = [], []
    alone = run_train_jobs(_jobs(files, tmp_path / "seq"), 1)
    both = run_train_jobs(
        _jobs(files, tmp_path / "par"),
        2,
        on_start=lambda job: started.append(job.key),
        on_finish=lambda job, record: finished.append(job.key),
    )
    assert started == ["kp", "ac"] and sorted(finished) == ["ac", "kp"]
    for key in ("kp", "ac"):
        assert alone[key]["threads"] == both[key]["threads"] == 1
        assert both[key]["wall_s"] > 0 and both[key]["cpu_s"] > 0  # measured in the training's own process
        a = load_file(tmp_path / "seq" / key / "model.safetensors")
        b = load_file(tmp_path / "par" / key / "model.safetensors")
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), key
        assert json.loads((tmp_path / "par" / key / "wall_s.json").read_text())["wall_s"] == both[key]["wall_s"]
    assert "acting epoch 1/1" in (tmp_path / "par" / "ac" / "train.log").read_text()  # its output, not ours


def test_a_shipped_point_model_arrives_with_its_fine_model(tmp_path):
    """What a Ray training task sends back (``train_job_shipped``) is the whole run folder: a coarse-to-fine point
    model's ``refine/`` too (it was dropped once, and the Ray run's f^k ran without its fine model)."""
    data = write_keypoint_set(tmp_path / "kp.hdf5", n=8, size=(160, 120))  # >= 2x the 64x48 input: refines
    overrides = dict(data=str(data), epochs=1, progress=False, valid_fraction=0.25, image_size=SIZE,
                     augment_factor=1, refine_crop=32)  # fmt: skip
    here = TrainJob("kp", "keypoint", "quick", dict(overrides, out=str(tmp_path / "here")), threads=1)
    shipped = TrainJob("kp", "keypoint", "quick", dict(overrides, out=str(tmp_path / "shipped")), threads=1)
    train_job(here)
    _, files = train_job_shipped(shipped)
    write_shipped(shipped, files)
    made = {p.relative_to(tmp_path / "here").as_posix() for p in (tmp_path / "here").rglob("*") if p.is_file()}
    assert "refine/model.safetensors" in made and set(files) == made - {"train.log"}
    for name in ("model.safetensors", "refine/model.safetensors"):
        a, b = load_file(tmp_path / "here" / name), load_file(tmp_path / "shipped" / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name


def test_a_trainings_log_shows_each_line_while_it_trains(tmp_path, monkeypatch):
    import buds.training

    log = tmp_path / "run" / "train.log"
    seen = []

    def fake_train(config):  # what the file holds while the training is still running
        print("keypoint epoch 1/16: step=15")
        seen.append(log.read_text())
        raise RuntimeError("stop here")

    monkeypatch.setattr(buds.training, "run", fake_train)
    job = TrainJob("kp", "keypoint", "quick", dict(data="x.hdf5", out=str(tmp_path / "run")), log=str(log))
    with pytest.raises(RuntimeError, match="stop here"):
        train_job(job)
    assert seen == ["keypoint epoch 1/16: step=15\n"]
