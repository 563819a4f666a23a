"""Checkpoints as plain files: ``model.safetensors`` + ``config.json`` (+ optimizer state for ``--resume``).

No pickle anywhere. ``config.json`` holds the training config, the model's architecture config, the model
class and the code version; normaliser statistics are buffers inside ``model.safetensors``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
from pathlib import Path

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from buds import __version__
from buds.errors import CheckpointError

MODEL_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
OPTIMIZER_FILE = "optimizer.safetensors"
TRAIN_STATE_FILE = "train_state.json"


def code_version() -> str:
    """``buds <version>`` plus the git commit when the source is a git checkout."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__}+{commit}" if commit else __version__


def _atomic(path: Path, write) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    write(tmp)
    os.replace(tmp, path)


def _write_json(path: Path, obj: dict) -> None:
    _atomic(path, lambda p: p.write_text(json.dumps(obj, indent=2)))


def save_checkpoint(out: str | os.PathLike, model: nn.Module, train_config, extra: dict | None = None) -> None:
    """Write ``model.safetensors`` and ``config.json`` into ``out`` (each by write-then-rename)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous().clone() for k, v in model.state_dict().items()}
    _atomic(out / MODEL_FILE, lambda p: save_file(state, str(p)))
    meta = {
        "model_class": type(model).__name__,
        "model": dataclasses.asdict(model.config),
        "train": train_config.to_json(),
        "code_version": code_version(),
        **(extra or {}),
    }
    _write_json(out / CONFIG_FILE, meta)


def save_train_state(out: str | os.PathLike, optimizer: torch.optim.Optimizer, state: dict) -> None:
    """Optimizer tensors to ``optimizer.safetensors``; hyperparameters and ``state`` (epoch, step) to JSON."""
    out = Path(out)
    sd = optimizer.state_dict()
    tensors = {
        f"{pid}.{name}": torch.as_tensor(value).detach().cpu().contiguous().clone()
        for pid, param_state in sd["state"].items()
        for name, value in param_state.items()
    }
    _atomic(out / OPTIMIZER_FILE, lambda p: save_file(tensors, str(p)))
    _write_json(out / TRAIN_STATE_FILE, {**state, "param_groups": sd["param_groups"]})


def load_train_state(out: str | os.PathLike, optimizer: torch.optim.Optimizer) -> dict:
    """Restore the optimizer from ``out`` and return the saved loop state (``epoch``, ``step``, ...).

    Raises:
        CheckpointError: the files are missing or do not match the optimizer.
    """
    out = Path(out)
    for name in (OPTIMIZER_FILE, TRAIN_STATE_FILE):
        if not (out / name).exists():
            raise CheckpointError(f"{out}: cannot resume, {name} is missing (train without --resume first)")
    state = json.loads((out / TRAIN_STATE_FILE).read_text())
    tensors = load_file(str(out / OPTIMIZER_FILE))
    per_param: dict[int, dict] = {}
    for key, value in tensors.items():
        pid, name = key.split(".", 1)
        per_param.setdefault(int(pid), {})[name] = value
    try:
        optimizer.load_state_dict({"state": per_param, "param_groups": state.pop("param_groups")})
    except (ValueError, KeyError) as exc:
        raise CheckpointError(f"{out}: optimizer state does not match this model ({exc})") from exc
    return state


def read_config(out: str | os.PathLike) -> dict:
    path = Path(out) / CONFIG_FILE
    if not path.exists():
        raise CheckpointError(f"{out}: no {CONFIG_FILE}; is this a `buds train` output folder?")
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise CheckpointError(f"{path}: not valid JSON ({exc})") from exc


def load_weights(out: str | os.PathLike, model: nn.Module) -> None:
    """Load ``model.safetensors`` from ``out`` into ``model``, strictly.

    Raises:
        CheckpointError: the file is missing or its keys/shapes do not match.
    """
    path = Path(out) / MODEL_FILE
    if not path.exists():
        raise CheckpointError(f"{out}: no {MODEL_FILE}; training did not finish an epoch")
    state = load_file(str(path))
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    wrong = [k for k in own if k in state and state[k].shape != own[k].shape]
    if missing or unexpected or wrong:
        raise CheckpointError(
            f"{path} does not match {type(model).__name__}: missing {missing[:5]}, "
            f"unexpected {unexpected[:5]}, "
            f"shape mismatch {wrong[:5]}; was config.json edited or the file replaced?"
        )
    model.load_state_dict(state)
