"""The training loop shared by every kind, readable top to bottom (nanoGPT style).

A training kind supplies the model, its training set, a ``objective(model, batch) -> loss`` and an
``evaluate(model) -> metrics`` on the validation split; this loop does the rest: seeding, DDP, Adam, the LR
schedule, tqdm, ``metrics.csv``/``metrics.json`` and checkpoints (``--resume`` continues from them).

``metrics.json`` is the run's "finished" marker (``buds reproduce`` skips a model that has one): it is removed when
training starts and written, by write-then-rename, only when every epoch finished with a finite loss. A NaN or inf
loss stops training with a :class:`~buds.errors.TrainingError` and no marker.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, Dataset, DistributedSampler
from tqdm import tqdm

from buds.data.atomic import atomic_write_text
from buds.errors import TrainingError
from buds.training import checkpoint
from buds.training.config import TrainConfig
from buds.training.distributed import (
    DistInfo,
    all_mean,
    barrier,
    broadcast_buffers,
    device_for,
    init_distributed,
)


@dataclass
class TrainResult:
    """What ``run`` returns: final validation metrics and the trained model (in eval mode)."""

    metrics: dict
    model: nn.Module
    out: Path


def learning_rate(step: int, base_lr: float, warmup_steps: int, total_steps: int, schedule: str = "constant") -> float:
    """Linear warm-up for ``warmup_steps``, then constant (the paper trains at a constant Adam lr) or, for
    ``schedule="cosine"``, a cosine decay to 0 at ``total_steps`` (short runs end on a settled checkpoint)."""
    if warmup_steps and step < warmup_steps:
        return base_lr * (step + 1) / warmup_steps
    if schedule == "cosine" and total_steps > warmup_steps:
        done = min(1.0, (step - warmup_steps) / (total_steps - warmup_steps))
        return base_lr * 0.5 * (1.0 + math.cos(math.pi * done))
    return base_lr


def epoch_generator(seed: int, epoch: int, stream: int, device: torch.device | str = "cpu") -> torch.Generator:
    """A generator for one epoch and purpose (shuffling, augmentation), so a resumed run draws the same."""
    g = torch.Generator(device=device)
    g.manual_seed((seed * 1_000_003 + epoch * 7919 + stream) % (2**63))
    return g


def seeded_init(seed: int, build: Callable[[], nn.Module]) -> nn.Module:
    """Build a model with weights drawn from ``seed`` without touching the caller's global RNG state."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


class Objective(nn.Module):
    """Wraps ``objective(model, batch)`` as a module so DDP's forward hooks see it (gradient all-reduce)."""

    def __init__(self, model: nn.Module, objective: Callable[[nn.Module, dict], torch.Tensor]):
        super().__init__()
        self.model, self.objective = model, objective

    def forward(self, batch: dict) -> torch.Tensor:
        return self.objective(self.model, batch)


def fit(
    model: nn.Module,
    train_set: Dataset,
    objective: Callable[[nn.Module, dict], torch.Tensor],
    evaluate: Callable[[nn.Module], dict],
    config: TrainConfig,
    prepare: Callable[[dict, torch.device, torch.Generator], dict],
    dist_info: DistInfo | None = None,
) -> TrainResult:
    """Train ``model`` on ``train_set`` for ``config.epochs`` epochs; see the module docstring.

    ``prepare(batch, device, generator)`` moves a collated batch to the device and augments it.
    """
    info = dist_info or init_distributed(config.device)
    device = device_for(config.device, info)
    out = Path(config.out)
    if info.is_main:
        out.mkdir(parents=True, exist_ok=True)
    model.to(device)
    # Channels-last convolutions: on this project's 2-core AVX2 CPU one training step of f^r took 0.55x the time,
    # of π^a's encoders 0.78x, of f^k 0.9x (benchmarks/bench_train.py); the same weights, another memory layout.
    model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)

    start_epoch, step, rows = 0, 0, []
    if config.resume and (out / checkpoint.RESUME_FILE).exists():
        state = checkpoint.load_resume_state(out, model, optimizer)
        start_epoch, step, rows = state["epoch"], state["step"], state.get("rows", [])
    elif config.resume:
        print(f"buds train: nothing to resume in {out}; starting from scratch")
    if info.is_main and start_epoch < config.epochs:
        (out / "metrics.json").unlink(missing_ok=True)  # not finished until every epoch is
    barrier(info)

    objective_module = Objective(model, objective)
    if info.enabled:
        objective_module = DistributedDataParallel(
            objective_module, device_ids=[device.index] if device.index is not None else None
        )
    steps_per_epoch = math.ceil(len(train_set) / (config.batch_size * info.world_size))
    total_steps = steps_per_epoch * config.epochs
    metrics: dict = {}
    best = _best_row(rows, config.keep_best)

    for epoch in range(start_epoch, config.epochs):
        shuffle = epoch_generator(config.seed, epoch, 0)
        if info.enabled:
            sampler = DistributedSampler(train_set, info.world_size, info.rank, shuffle=True, seed=config.seed)
            sampler.set_epoch(epoch)
            loader = DataLoader(train_set, config.batch_size, sampler=sampler, drop_last=False)
        else:
            loader = DataLoader(train_set, config.batch_size, shuffle=True, generator=shuffle)
        aug = epoch_generator(config.seed, epoch, 1 + info.rank, device)

        model.train()
        losses = []
        bar = tqdm(
            loader,
            desc=f"{config.kind} epoch {epoch + 1}/{config.epochs}",
            disable=not (info.is_main and config.progress),
            leave=False,
        )
        for batch in bar:
            lr = learning_rate(step, config.lr, config.warmup_steps, total_steps, config.lr_schedule)
            for group in optimizer.param_groups:
                group["lr"] = lr
            loss = objective_module(prepare(batch, device, aug))
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            # DDP averages gradients over ranks, so a non-finite gradient is seen by every rank at the same step.
            grad_norm = nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip or math.inf)
            if not (math.isfinite(loss.item()) and math.isfinite(float(grad_norm))):
                raise TrainingError(
                    f"{out}: {config.kind} training stopped at epoch {epoch + 1}, step {step + 1}: the loss is "
                    f"{loss.item()} (gradient norm {float(grad_norm)}); check the data with `buds data validate "
                    f"{config.data}` or lower the learning rate ({config.lr}). The run is not marked finished."
                )
            optimizer.step()
            step += 1
            losses.append(loss.item())
            bar.set_postfix(loss=f"{losses[-1]:.4f}")
        train_loss = all_mean(sum(losses) / max(len(losses), 1), info)

        validated = (epoch + 1) % config.valid_every == 0 or epoch + 1 == config.epochs
        if info.is_main:
            model.eval()
            with torch.no_grad():
                metrics = evaluate(model) if validated else {}
            row = {"epoch": epoch + 1, "step": step, "lr": lr, "train_loss": train_loss, **metrics}
            rows.append(row)
            print(
                f"{config.kind} epoch {epoch + 1}/{config.epochs}: "
                + ", ".join(
                    f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items() if k != "epoch"
                )
            )
            # The resume state first: a kill after it redoes nothing; a kill before it redoes this epoch.
            checkpoint.save_resume_state(out, model, optimizer, {"epoch": epoch + 1, "step": step, "rows": rows})
            # The checkpoint holds the best validated epoch so far (or the last epoch).
            if (validated or not config.keep_best) and _better(row, best, config.keep_best):
                best = row
                checkpoint.save_checkpoint(out, model, config)
            atomic_write_text(out / "metrics.csv", _csv(rows))
        # Rank 0's buffers to every rank: BatchNorm statistics, and what its evaluation set (f^r's threshold).
        broadcast_buffers(model, info)
        barrier(info)

    if config.keep_best and best is not None and best is not rows[-1]:
        checkpoint.load_weights(out, model)  # the returned model is the saved one: the best epoch
        print(f"{config.kind}: kept epoch {best['epoch']} of {len(rows)} (lowest {config.keep_best})")
    if info.is_main:

        def own(row: dict) -> dict:
            return {k: v for k, v in row.items() if k not in ("epoch", "step", "lr", "train_loss")}

        if config.keep_best and best is not None:  # the metrics of the saved epoch
            metrics = {**own(best), "kept_epoch": best["epoch"]}
        elif not metrics and rows:  # resumed a finished run: report its last metrics
            metrics = own(rows[-1])
        atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=2))
    model.eval()
    return TrainResult(metrics=metrics, model=model, out=out)


def _best_row(rows: list[dict], metric: str) -> dict | None:
    """The row of the best epoch so far by ``metric`` (lowest; the first on ties), or the last row without one."""
    if not rows:
        return None
    if not metric:
        return rows[-1]
    scored = [r for r in rows if isinstance(r.get(metric), (int, float)) and math.isfinite(r[metric])]
    return min(scored, key=lambda r: r[metric]) if scored else rows[-1]


def _better(row: dict, best: dict | None, metric: str) -> bool:
    """Whether the epoch of ``row`` replaces the saved one: always without ``metric`` or without a validation
    value of it (no validation set: the last epoch is kept), else if it is lower than the best so far."""
    value = row.get(metric) if metric else None
    if best is None or not isinstance(value, (int, float)):
        return True
    previous = best.get(metric)
    if not isinstance(previous, (int, float)) or not math.isfinite(previous):
        return True
    return math.isfinite(value) and value < previous


def _csv(rows: list[dict]) -> str:
    """``metrics.csv``: one row per finished epoch (every column any row has; blank where a row lacks it)."""
    text = io.StringIO()
    columns = list(dict.fromkeys(k for row in rows for k in row))  # epochs without validation lack its columns
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()
