"""``buds eval`` end to end with a tiny models folder of untrained checkpoints."""

from __future__ import annotations

import json

import pytest

from buds.cli.main import main
from buds.errors import CheckpointError
from buds.evaluation import load_method
from buds.evaluation.failures import LABELS
from buds.sim.task import make_task

TASK = "workcell"  # the models fixture (conftest) writes MODELS/workcell/<part>/


def eval_json(capsys, *args) -> dict:
    argv = ["eval", "--task", TASK, "--trials", "2", "--width", "64", "--height", "48", "--json"]
    assert main([*argv, *args]) == 0
    return json.loads(capsys.readouterr().out)


def check_shape(result: dict, method: str) -> None:
    assert set(result) == {
        "task",
        "variant",
        "start",
        "method",
        "mean",
        "std",
        "trials",
        "failures",
        "latency_ms",
        "versions",
    }
    assert {"buds_commit", "mujoco", "torch", "numpy"} <= set(result["versions"])  # what made the figures
    assert result["task"] == TASK and result["method"] == method and result["variant"] == "train"
    assert 0.0 <= result["mean"] <= 1.0 and 0.0 <= result["std"] <= 1.0
    assert [t["seed"] for t in result["trials"]] == [100_000, 100_001]
    for t in result["trials"]:
        assert 0.0 <= t["progress"] <= 1.0
        assert t["failure"] in (None, *LABELS)
    assert set(result["failures"]) == set(LABELS)  # the paper's four, and "error" for a trial that raised
    assert sum(result["failures"].values()) == sum(t["failure"] is not None for t in result["trials"])
    assert set(result["latency_ms"]) == {"median", "p95"}


@pytest.mark.parametrize("method,max_steps", [("buds", 25), ("monolithic", 4)])
def test_eval_cli_json(models, capsys, method, max_steps):
    result = eval_json(capsys, "--method", method, "--models", str(models), "--max-steps", str(max_steps))
    check_shape(result, method)
    if method == "monolithic":
        assert result["latency_ms"]["median"] is not None  # its policy ran every step
    assert all(t["failure"] is not None for t in result["trials"])  # progress is always 0 on the bare table


def test_eval_shows_a_bar_of_finished_trials_on_stderr_unless_no_progress(models, capsys):
    argv = ["--method", "monolithic", "--models", str(models), "--max-steps", "2"]
    check_shape(eval_json(capsys, *argv), "monolithic")  # stdout stays the JSON alone
    assert main(["eval", "--task", TASK, "--trials", "2", "--width", "64", "--height", "48", *argv]) == 0
    err = capsys.readouterr().err
    assert "eval workcell monolithic" in err and "2/2" in err
    assert (
        main(["eval", "--task", TASK, "--trials", "2", "--width", "64", "--height", "48", "--no-progress", *argv]) == 0
    )
    assert "eval workcell" not in capsys.readouterr().err


def test_loading_a_method_leaves_autograd_on(models):
    import torch

    load_method("buds", models, make_task(TASK))
    assert torch.is_grad_enabled()  # a later training in the same process must still get gradients


def test_missing_models_folder_is_a_clear_error(tmp_path, capsys):
    with pytest.raises(CheckpointError, match="acting"):
        load_method("buds", tmp_path, make_task(TASK))
    assert main(["eval", "--task", TASK, "--method", "buds", "--models", str(tmp_path), "--trials", "1"]) == 2
    assert "buds train" in capsys.readouterr().err


def test_start_condition_on_a_task_without_one_is_a_config_error():
    from buds.errors import ConfigError
    from buds.evaluation import EvalConfig

    with pytest.raises(ConfigError, match="no start condition"):
        EvalConfig(task=TASK, method="oracle", start="occluded").make_task()
