"""``buds select``: the candidate BUDS does best with on the selection seeds is kept; nothing else changes."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from buds.cli.main import main
from buds.errors import CheckpointError, ConfigError
from buds.evaluation import evaluate
from buds.evaluation.select import SELECTION_SEED_OFFSET, SelectConfig, select_part

TASK = "workcell"


@pytest.fixture
def candidates(models, tmp_path):
    """Three copies of the fixture's acting run folder, told apart by a marker file."""
    out = []
    for i in range(3):
        c = tmp_path / f"acting_seed{i}"
        shutil.copytree(models / TASK / "acting", c)
        (c / "which").write_text(str(i))
        out.append(c)
    return out


def _fake_scores(monkeypatch, means):
    """Replace the evaluation by one that scores a candidate by its marker; returns the configs it saw."""
    seen = []

    def fake(config):
        acting = Path(config.models) / config.task / "acting"
        seen.append((config, acting.resolve(), {p.name: p.resolve() for p in acting.parent.iterdir()}))
        mean = means[int((acting / "which").read_text())]
        return {"mean": mean, "std": 0.0, "failures": {"acting": round(10 * (1 - mean))}}

    monkeypatch.setattr(evaluate, "run", fake)
    return seen


def test_the_best_candidate_on_the_selection_seeds_is_copied_with_its_record(models, candidates, tmp_path, monkeypatch):
    seen = _fake_scores(monkeypatch, {0: 0.4, 1: 0.7, 2: 0.5})
    out = tmp_path / "chosen"
    record = select_part(
        SelectConfig(
            task=TASK, models=str(models), candidates=tuple(map(str, candidates)), out=str(out), trials=7,
            width=96, height=72,
        )
    )  # fmt: skip
    assert record["chosen"] == str(candidates[1].resolve())
    assert (out / "which").read_text() == "1" and (out / "model.safetensors").exists()
    assert json.loads((out / "selection.json").read_text()) == record
    assert [c["mean"] for c in record["candidates"]] == [0.4, 0.7, 0.5]
    # Each candidate ran in the acting slot, every other part came from the models folder, on the selection seeds.
    for (config, acting, parts), candidate in zip(seen, candidates, strict=True):
        assert config.method == "buds" and config.trials == 7 and config.seed_offset == SELECTION_SEED_OFFSET
        assert (config.width, config.height, config.ray) == (96, 72, "")  # the size the report's rows use
        assert acting == candidate.resolve()
        assert parts["keypoint"] == (models / TASK / "keypoint").resolve()
        assert parts["restab"] == (models / TASK / "restab").resolve()
    assert not list(tmp_path.glob("*.partial"))


def test_a_tie_goes_to_the_earlier_candidate(models, candidates, tmp_path, monkeypatch):
    _fake_scores(monkeypatch, {0: 0.5, 1: 0.5, 2: 0.5})
    config = SelectConfig(
        task=TASK, models=str(models), candidates=tuple(map(str, candidates)), out=str(tmp_path / "c")
    )
    assert select_part(config)["chosen"] == str(candidates[0].resolve())


def test_selecting_on_the_reported_seeds_an_existing_out_or_a_non_run_folder_is_refused(models, candidates, tmp_path):
    base = dict(task=TASK, models=str(models), candidates=tuple(map(str, candidates)), out=str(tmp_path / "new"))
    with pytest.raises(ConfigError, match="would select on the seeds the report's rows use"):
        SelectConfig(**base, seed_offset=20)
    with pytest.raises(ConfigError, match="exists"):
        SelectConfig(**{**base, "out": str(candidates[0])})
    with pytest.raises(ConfigError, match="at least two candidates"):
        SelectConfig(**{**base, "candidates": (str(candidates[0]),)})
    with pytest.raises(CheckpointError, match="not a `buds train` run folder"):
        SelectConfig(**{**base, "candidates": (str(candidates[0]), str(tmp_path))})


@pytest.mark.slow
def test_buds_select_runs_real_rollouts_from_the_command_line(models, candidates, tmp_path, capsys):
    out = tmp_path / "chosen"
    code = main(
        [
            "select", "--task", TASK, "--models", str(models), "--candidates", f"{candidates[0]},{candidates[1]}",
            "--out", str(out), "--trials", "1", "--json",
        ]
    )  # fmt: skip
    assert code == 0
    record = json.loads(capsys.readouterr().out)
    assert len(record["candidates"]) == 2 and record["seeds"] == [101000, 101001]
    assert (out / "selection.json").exists() and (out / "config.json").exists()
