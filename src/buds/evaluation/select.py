"""Rollout selection: of several trained candidates for one learned part, keep the one BUDS does best with.

robomimic selects a policy by its success in rollouts, not by validation loss; one training seed of the quick π^a
moves Marker Cap's BUDS row by ±10 points (docs/learning.md, seventh and ninth passes), and the seeds keep their
ranks from one set of evaluation seeds to the next. :func:`select_part` runs ``buds`` once per candidate, with the
candidate in the part's slot and every other part from ``models``, on *selection seeds*: evaluation seeds from
``EVAL_SEED_BASE + SELECTION_SEED_OFFSET`` on, apart from those the report's rows use (offsets below
:data:`SELECTION_SEED_OFFSET`). It copies the best candidate's run folder to ``out`` with ``selection.json`` (every
candidate's success and failures). Nothing in ``models`` or in a candidate is changed.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from buds.errors import CheckpointError, ConfigError
from buds.seeds import EVAL_SEED_BASE

SELECTION_SEED_OFFSET = 1000  # selection trials use seeds 101000 + i; the report's rows use 100000 + [0, 1000)
SELECTION_FILE = "selection.json"
PARTS = ("keypoint", "grasp", "restab", "acting")  # the run folders BUDS reads from models/<task>/


@dataclass(frozen=True)
class SelectConfig:
    """One selection.

    Attributes:
        task: registered task name.
        models: models folder (``models/<task>/<part>/``) holding every part but the one selected.
        candidates: run folders of the candidates (``buds train`` outputs, e.g. one per training seed).
        out: where the chosen candidate's run folder is copied (must not exist yet).
        part: the part selected (``acting``, ``keypoint``, ``grasp``, ``restab``).
        trials: selection trials per candidate.
        seed_offset: the selection seeds' offset (>= :data:`SELECTION_SEED_OFFSET`).
        workers: parallel processes per evaluation.
        width, height: camera image size of the evaluations (the size the candidates and the report's rows use).
        ray: a Ray cluster's address for the evaluations (``EvalConfig.ray``; empty: this machine).
        method: the method each candidate is evaluated in (``buds``; ``buds+oracle-restab`` where f^r is trained
            after π^a on its rollouts, so none exists yet): one that loads ``part``.
    """

    task: str
    models: str
    candidates: tuple[str, ...]
    out: str
    part: str = "acting"
    trials: int = 20
    seed_offset: int = SELECTION_SEED_OFFSET
    workers: int = 1
    width: int = 160
    height: int = 120
    ray: str = ""
    method: str = "buds"

    def __post_init__(self):
        from buds.pipeline.plan import parts_loaded

        if self.part not in PARTS:
            raise ConfigError(f"SelectConfig.part={self.part!r}; allowed: {', '.join(PARTS)}")
        if self.part not in parts_loaded(self.method):
            raise ConfigError(
                f"SelectConfig.method={self.method!r} does not load the {self.part} part it would select; "
                f"use buds or a buds+oracle-<other part> method"
            )
        if len(self.candidates) < 2:
            raise ConfigError(f"give at least two candidates to select from (got {len(self.candidates)})")
        if self.trials < 1:
            raise ConfigError(f"SelectConfig.trials={self.trials}; must be >= 1")
        if self.seed_offset < SELECTION_SEED_OFFSET:
            raise ConfigError(
                f"seed offset {self.seed_offset} would select on the seeds the report's rows use (offsets below "
                f"{SELECTION_SEED_OFFSET}); use --seed-offset {SELECTION_SEED_OFFSET} or more"
            )
        if Path(self.out).exists():
            raise ConfigError(f"{self.out} exists; give a new folder for the chosen candidate (nothing is overwritten)")
        for c in self.candidates:
            if not (Path(c) / "config.json").exists():
                raise CheckpointError(f"candidate {c} is not a `buds train` run folder (no config.json)")


def select_part(config: SelectConfig) -> dict:
    """Evaluate every candidate in BUDS on the selection seeds, copy the best to ``config.out``; returns the
    selection record (also written to ``out/selection.json``). Ties go to the earlier candidate."""
    from buds.evaluation.evaluate import EvalConfig
    from buds.evaluation.evaluate import run as evaluate

    scores = []
    with tempfile.TemporaryDirectory(prefix="buds-select-") as tmp:
        for i, candidate in enumerate(config.candidates):
            root = Path(tmp) / str(i)
            _link_models(root / config.task, Path(config.models) / config.task, config.part, Path(candidate))
            result = evaluate(
                EvalConfig(
                    task=config.task,
                    method=config.method,
                    models=str(root),
                    trials=config.trials,
                    workers=config.workers,
                    seed_offset=config.seed_offset,
                    width=config.width,
                    height=config.height,
                    ray=config.ray,
                )
            )
            scores.append(
                {
                    "candidate": str(Path(candidate).resolve()),
                    "mean": result["mean"],
                    "std": result["std"],
                    "failures": result["failures"],
                }
            )
    best = max(range(len(scores)), key=lambda i: (scores[i]["mean"], -i))
    record = {
        "task": config.task,
        "part": config.part,
        "method": config.method,
        "chosen": scores[best]["candidate"],
        "seeds": [EVAL_SEED_BASE + config.seed_offset, EVAL_SEED_BASE + config.seed_offset + config.trials],  # [a, b)
        "trials": config.trials,
        "candidates": scores,
    }
    out = Path(config.out)
    partial = out.with_name(out.name + ".partial")  # renamed when whole: ``out`` never holds half a copy
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(config.candidates[best], partial)
    (partial / SELECTION_FILE).write_text(json.dumps(record, indent=2) + "\n")
    partial.rename(out)
    return record


def _link_models(root: Path, models: Path, part: str, candidate: Path) -> None:
    """``root/<p>`` links to ``models/<p>`` for every part present there, and ``root/<part>`` to ``candidate``."""
    root.mkdir(parents=True)
    for p in PARTS:
        source = candidate if p == part else models / p
        if p == part or (source / "config.json").exists():
            os.symlink(source.resolve(), root / p)


__all__ = ["PARTS", "SELECTION_FILE", "SELECTION_SEED_OFFSET", "SelectConfig", "select_part"]
