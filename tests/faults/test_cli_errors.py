"""Every command the issue listed as a raw traceback or accepted nonsense: one clear line, exit 2, nothing written."""

from __future__ import annotations

import errno

import mujoco
import pytest

from buds.cli.errors import describe
from buds.cli.main import main
from buds.cli.options import cores
from buds.errors import ConfigError


@pytest.mark.parametrize("command", ["render", "collect", "check-task"])
def test_start_on_a_task_without_starts(command, tmp_path, fails_cleanly):
    extra = {
        "render": ["--out", tmp_path / "r"],
        "collect": ["--kind", "keypoint", "--out", tmp_path / "k.hdf5"],
        "check-task": [],
    }[command]
    fails_cleanly(command, "--task", "marker_cap", "--start", "clean", *extra, expect=("marker_cap", "start"))
    assert list(tmp_path.iterdir()) == []


def test_render_negative_seed(tmp_path, fails_cleanly):
    fails_cleanly("render", "--task", "marker_cap", "--seed", "-1", "--out", tmp_path / "r", expect=("--seed", "-1"))


@pytest.mark.parametrize("command", ["render", "reproduce"])
def test_out_onto_an_existing_file(command, tmp_path, fails_cleanly):
    existing = tmp_path / "file.txt"
    existing.write_text("keep me")
    extra = ["--task", "marker_cap"] if command == "render" else []
    fails_cleanly(command, *extra, "--out", existing, expect=("existing file",))
    assert existing.read_text() == "keep me"


def test_random_colours_named_or_refused(tmp_path, fails_cleanly):
    from buds.cli.options import random_colours

    assert [random_colours(t) for t in ("none", "table", "all")] == ["", "table", "all"]
    out = tmp_path / "k.hdf5"
    argv = ["collect", "--task", "marker_cap", "--kind", "keypoint", "--out", out, "--random-colours", "purple"]
    fails_cleanly(*argv, expect=("--random-colours", "purple", "none, table, all"))
    assert not out.exists()


@pytest.mark.parametrize("steps", ["-1", "0"])
def test_bench_steps_must_be_a_count(steps, fails_cleanly):
    fails_cleanly("bench", "sim", "--steps", steps, expect=("--steps", steps))


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "sim", "--size", "99999x99999"],
        ["collect", "--task", "marker_cap", "--kind", "keypoint", "--size", "99999x120", "--out", "{tmp}/k.hdf5"],
        ["collect", "--task", "marker_cap", "--kind", "keypoint", "--size", "0x0", "--out", "{tmp}/k.hdf5"],
        ["eval", "--task", "marker_cap", "--method", "oracle", "--width", "99999"],
        ["render", "--task", "marker_cap", "--size", "64x99999", "--out", "{tmp}/r"],
    ],
    ids=["bench-huge", "collect-huge", "collect-0x0", "eval-huge", "render-huge"],
)
def test_image_sizes_within_what_the_renderer_supports(argv, tmp_path, fails_cleanly):
    fails_cleanly(*[a.replace("{tmp}", str(tmp_path)) for a in argv], expect=("16..4096",))
    assert list(tmp_path.iterdir()) == []


def test_reproduce_unknown_method_and_bad_trials_before_any_work(tmp_path, fails_cleanly):
    out = tmp_path / "run"
    fails_cleanly("reproduce", "--preset", "tiny", "--out", out, "--methods", "nope", expect=("nope", "buds"))
    for trials in ("0", "-1"):
        fails_cleanly("reproduce", "--preset", "tiny", "--out", out, "--trials", trials, expect=("--trials",))
    assert not out.exists(), "nothing was collected or trained"


def test_workers_capped_at_the_cores(fails_cleanly):
    fails_cleanly("check-task", "--task", "marker_cap", "--workers", "1000", expect=("1000", f"{cores()} CPU"))
    fails_cleanly("eval", "--task", "marker_cap", "--method", "oracle", "--workers", "0", expect=("--workers",))


@pytest.mark.parametrize(
    "argv",
    [
        ["collect", "--task", "marker_cap", "--kind", "keypoint", "--n", "0", "--out", "x.hdf5"],
        ["collect", "--task", "marker_cap", "--kind", "keypoint", "--seed", "-3", "--out", "x.hdf5"],
        ["train", "keypoint", "--data", "x.hdf5", "--out", "o", "--epochs", "0"],
        ["train", "keypoint", "--data", "x.hdf5", "--out", "o", "--batch-size", "-1"],
        ["eval", "--task", "marker_cap", "--method", "oracle", "--trials", "0"],
        ["eval", "--task", "marker_cap", "--method", "oracle", "--seed-offset", "-1"],
        ["data", "view", "x.hdf5", "--out", "v", "--max-images", "0"],
    ],
)
def test_every_count_and_seed_is_range_checked(argv, fails_cleanly, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails_cleanly(*argv)
    assert list(tmp_path.iterdir()) == []


def test_debug_shows_the_traceback(tmp_path):
    argv = ["collect", "--task", "marker_cap", "--kind", "keypoint", "--start", "x", "--out", str(tmp_path / "k.h5")]
    assert main(argv) == 2
    with pytest.raises(ConfigError, match="marker_cap"):
        main(["--debug", *argv])
    with pytest.raises(ConfigError, match="marker_cap"):
        main([*argv, "--debug"])


def test_library_errors_are_one_line():
    full = OSError(errno.ENOSPC, "No space left on device", "/data/x.hdf5")
    message, status = describe(full)
    assert status == 2 and message.startswith("/data/x.hdf5: No space left on device") and "disk is full" in message
    message, status = describe(mujoco.FatalError("Offscreen framebuffer is not complete"))
    assert status == 2 and "FatalError" in message
    from safetensors import SafetensorError

    assert describe(SafetensorError("header too large"))[1] == 2
    message, status = describe(ZeroDivisionError("x"))
    assert status == 1 and "a bug in buds" in message and "--debug" in message
