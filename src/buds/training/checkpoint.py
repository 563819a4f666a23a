"""Checkpoints as plain files: ``model.safetensors`` + ``config.json``, and ``resume.safetensors`` for ``--resume``.

No pickle anywhere. ``config.json`` holds the training config, the model's architecture config, the model
class, the code version and ``model_sha256``, the SHA-256 of ``model.safetensors``, checked on every load. The
tensor file's own header repeats the model class and architecture, so an edited ``config.json`` (say its
``image_size``) no longer matches the weights and is refused. Normaliser statistics are buffers inside the weights.

``resume.safetensors`` is one file holding everything a resumed run needs (weights, optimizer state, epoch, step and
the metrics rows so far), so a kill at any moment leaves it consistent: a resumed run redoes at most one epoch and
ends on the weights an uninterrupted run ends on (every epoch draws from generators seeded by (seed, epoch)).
Every file is written by write-then-rename.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import subprocess
from pathlib import Path

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save_file
from torch import nn

from buds import __version__
from buds.data.atomic import atomic_write, atomic_write_text
from buds.errors import CheckpointError, TrainingError

MODEL_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
RESUME_FILE = "resume.safetensors"
HASH_KEY = "model_sha256"
_META_CLASS, _META_ARCH = "buds_model_class", "buds_model_config"

log = logging.getLogger(__name__)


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


def sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _arch_json(model: nn.Module) -> str:
    return json.dumps(dataclasses.asdict(model.config), sort_keys=True)


def _same_arch(stored_json: str, model: nn.Module) -> bool:
    """Whether the architecture stored beside the weights is the model's. A field the stored one lacks (added to
    the config class after those weights were written) must hold its default."""
    try:
        stored = json.loads(stored_json)
    except ValueError:
        return False
    current = json.loads(_arch_json(model))
    defaults = {f.name: f.default for f in dataclasses.fields(model.config) if f.default is not dataclasses.MISSING}
    added = {k: v for k, v in current.items() if k not in stored}
    return {k: current.get(k) for k in stored} == stored and all(
        k in defaults and json.loads(json.dumps(defaults[k])) == v for k, v in added.items()
    )


def check_finite(tensors: dict[str, torch.Tensor], where: str, error: type[Exception]) -> None:
    """Raise ``error`` naming the non-finite floating-point tensors of ``tensors``."""
    bad = [k for k, v in tensors.items() if v.is_floating_point() and not torch.isfinite(v).all()]
    if bad:
        raise error(f"{where}: {len(bad)} of {len(tensors)} tensors hold NaN or inf (first: {', '.join(bad[:3])})")


def _state(model: nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().contiguous().clone() for k, v in model.state_dict().items()}


def save_checkpoint(out: str | os.PathLike, model: nn.Module, train_config, extra: dict | None = None) -> None:
    """Write ``model.safetensors`` then ``config.json`` (with the weights' SHA-256) into ``out``.

    Raises:
        TrainingError: the model holds NaN or inf; nothing is written.
        CheckpointError: a write failed (a full disk); see the message for what is left.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = _state(model)
    check_finite(state, f"{out}: refusing to save {type(model).__name__}", TrainingError)
    header = {_META_CLASS: type(model).__name__, _META_ARCH: _arch_json(model)}
    digest: list[str] = []

    def write(tmp: Path) -> None:
        save_file(state, str(tmp), metadata=header)
        digest.append(sha256(tmp))

    try:
        atomic_write(out / MODEL_FILE, write)
    except OSError as exc:
        raise CheckpointError(f"{out}: cannot write {MODEL_FILE} ({exc}); the previous checkpoint is intact") from exc
    meta = {
        "model_class": type(model).__name__,
        "model": dataclasses.asdict(model.config),
        "train": train_config.to_json(),
        "code_version": code_version(),
        HASH_KEY: digest[0],
        **(extra or {}),
    }
    try:
        atomic_write_text(out / CONFIG_FILE, json.dumps(meta, indent=2))
    except OSError as exc:  # the new weights are in place but the old config.json's hash no longer matches them
        raise CheckpointError(
            f"{out}: cannot write {CONFIG_FILE} ({exc}); the checkpoint no longer verifies, save it again"
        ) from exc


def save_resume_state(out: str | os.PathLike, model: nn.Module, optimizer: torch.optim.Optimizer, state: dict) -> None:
    """Weights, optimizer tensors and the loop's ``state`` (JSON: epoch, step, rows) in one ``resume.safetensors``."""
    sd = optimizer.state_dict()
    tensors = {f"model/{k}": v for k, v in _state(model).items()}
    for pid, param_state in sd["state"].items():
        for name, value in param_state.items():
            tensors[f"optimizer/{pid}/{name}"] = torch.as_tensor(value).detach().cpu().contiguous().clone()
    header = {"state": json.dumps({**state, "param_groups": sd["param_groups"]})}
    atomic_write(Path(out) / RESUME_FILE, lambda tmp: save_file(tensors, str(tmp), metadata=header))


def load_resume_state(out: str | os.PathLike, model: nn.Module, optimizer: torch.optim.Optimizer) -> dict:
    """Restore ``model`` and ``optimizer`` from ``out/resume.safetensors``; return the loop state.

    Raises:
        CheckpointError: the file is damaged or does not match this model and optimizer.
    """
    path = Path(out) / RESUME_FILE
    try:
        with safe_open(str(path), "pt") as f:
            state = json.loads((f.metadata() or {})["state"])
        tensors = load_file(str(path))
    except (SafetensorError, OSError, KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: damaged resume state ({exc}); train again without --resume") from exc
    check_finite(tensors, str(path), CheckpointError)
    weights = {k[len("model/") :]: v for k, v in tensors.items() if k.startswith("model/")}
    per_param: dict[int, dict] = {}
    for key, value in tensors.items():
        if key.startswith("optimizer/"):
            _, pid, name = key.split("/", 2)
            per_param.setdefault(int(pid), {})[name] = value
    try:
        model.load_state_dict(weights)
        optimizer.load_state_dict({"state": per_param, "param_groups": state.pop("param_groups")})
    except (RuntimeError, ValueError, KeyError) as exc:
        raise CheckpointError(
            f"{path}: does not match this model and optimizer ({exc}); train without --resume"
        ) from exc
    return state


def read_config(out: str | os.PathLike) -> dict:
    """The ``config.json`` of a run folder, checked to be a JSON object.

    Raises:
        CheckpointError: missing, not JSON, or not an object.
    """
    path = Path(out) / CONFIG_FILE
    if not path.exists():
        raise CheckpointError(f"{out}: no {CONFIG_FILE}; is this a `buds train` output folder?")
    try:
        meta = json.loads(path.read_text())
    except (ValueError, OSError) as exc:
        raise CheckpointError(f"{path}: not valid JSON ({exc})") from exc
    if not isinstance(meta, dict):
        raise CheckpointError(f"{path}: holds a JSON {type(meta).__name__}, expected an object; retrain the model")
    for key, kind in (("model", dict), ("train", dict), ("model_class", str)):
        if not isinstance(meta.get(key), kind):
            raise CheckpointError(f"{path}: {key!r} missing or not a JSON {kind.__name__}; retrain the model")
    return meta


def load_weights(out: str | os.PathLike, model: nn.Module, meta: dict | None = None) -> None:
    """Load ``model.safetensors`` from ``out`` into ``model``: hash, architecture, keys, shapes and finiteness.

    Raises:
        CheckpointError: missing or damaged file, a hash or architecture that does not match ``config.json``,
        keys or shapes that do not match the model, or NaN/inf weights.
    """
    path = Path(out) / MODEL_FILE
    if not path.exists():
        raise CheckpointError(f"{out}: no {MODEL_FILE}; training did not finish an epoch")
    meta = read_config(out) if meta is None else meta
    expected = meta.get(HASH_KEY)
    if expected is None:
        log.warning("%s: config.json has no %s (written by an older buds); the weights are not verified", out, HASH_KEY)
    elif sha256(path) != expected:
        raise CheckpointError(
            f"{path}: SHA-256 differs from the one in config.json: the file was damaged or replaced; retrain"
        )
    try:
        with safe_open(str(path), "pt") as f:
            header = f.metadata() or {}
        state = load_file(str(path))
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{path}: damaged tensor file ({exc}); retrain") from exc
    if _META_ARCH in header and not _same_arch(header[_META_ARCH], model):
        raise CheckpointError(
            f"{out}: config.json's model section {_arch_json(model)} does not match the one the weights were "
            f"trained with {header[_META_ARCH]}; was config.json edited?"
        )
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
    check_finite(state, str(path), CheckpointError)
    model.load_state_dict(state)
