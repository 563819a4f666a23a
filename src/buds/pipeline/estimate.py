"""Seconds each stage item of ``buds reproduce`` is expected to take: what the progress display and ``--dry-run``
count down from.

Three sources, best first (each estimate says which):

- ``recorded``: the item is finished in the output folder; a run reuses it, and its time is the one recorded
  when it was made.
- ``previous run``: a like item (the same collection kind, model or method) finished in the output folder; its
  rate per item, per model or per trial. Training rates are used only when that run had the same preset.
- ``built-in``: :data:`COLLECT_S_PER_ITEM` (Jacket Zip's own in :data:`COLLECT_S_PER_ITEM_BY_TASK`),
  :data:`TRAIN_S` and :data:`EVAL_S_PER_TRIAL`, measured on this project's 2-core machine, mostly on Marker Cap
  (each table says where its figures come from). Other tasks differ, and evaluation depends on success (a trial
  that goes further takes longer): Jacket Zip's from-scratch run of the sixteenth pass took 0.64 times its
  built-in estimate to evaluate.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from buds.pipeline.items import StageItem, done_file
from buds.pipeline.plan import DATASETS, SELECT_KIND, acting_sets, candidate_seed
from buds.pipeline.times import item_record

if TYPE_CHECKING:
    from buds.pipeline.reproduce import ReproduceConfig

# Collection seconds per item (demo, image, rollout) by collection kind: CPU seconds of the Marker Cap collections
# of issue 11's third pass (1 process; the keypoint camera rendered 320x240 then, 640x480 since the tenth pass:
# its 30-image keypoint and grasp sets took 15-24 s of wall time each on 2 workers at either size).
COLLECT_S_PER_ITEM = {
    "acting": 3.0,
    "bimanual": 5.0,
    "grasp": 0.96,
    "keypoint": 0.94,
    "restab": 7.3,
    "stabilizer": 1.8,
    "subset": 0.05,
    "union": 0.05,  # f^r's scripted and π^a rollouts joined into one set: a copy
}
# Where a task's physics makes collection much slower than Marker Cap's: CPU seconds per item of its from-scratch
# run (Jacket Zip: the nineteenth pass's run C, 35b0dd7, 2 workers; its cloth settles before every image).
COLLECT_S_PER_ITEM_BY_TASK = {
    "jacket_zip": {"acting": 5.2, "grasp": 15.0, "keypoint": 4.6, "restab": 27.5},
}
# Training seconds per model folder, by reproduce preset. quick: CPU seconds on 1 thread (the default
# ``--train-threads``) of the twenty-first pass's Marker Cap run from scratch (d4a0717: f^k on half the heatmap
# decoder, f^g on the full one; two or three trainings side by side); bc_stabilizer and monolithic scaled from
# older 2-thread times by the acting model's ratio (not re-measured). π^a on another number of demos
# (``acting_<N>``): see :func:`_builtin`.
TRAIN_S = {
    "quick": {
        "keypoint": 428.0,
        "grasp": 330.0,
        "restab": 602.0,
        "acting": 355.0,
        "acting_40": 379.0,
        "bc_stabilizer": 140.0,
        "monolithic": 309.0,
    },
    "tiny": {  # one thread, one after another, on the shared cores (benchmarks/bench_train_jobs.py)
        "keypoint": 4.0,
        "grasp": 2.0,
        "restab": 2.0,
        "acting": 3.0,
        "acting_40": 3.0,
        "bc_stabilizer": 2.0,
        "monolithic": 9.0,
    },
}
# Evaluation wall seconds per trial by method, on 1 worker process beside 1-2 other jobs: the 20-trial rows of
# issue 11's fifth pass (Marker Cap, Cut Vegetable, Pepper Grinder; BUDS 21.5 / 37.2 / 36.3 s, the oracle 7.8 s
# on Cut Vegetable). A trial that goes further takes longer, so better models make evaluation slower. The
# BC-Stabilizer and Monolithic rates are BUDS's scaled by their older ratio to it (not re-measured). No-Restable:
# Cut Vegetable's 20-trial row of the fourteenth pass (29.4 s; BUDS 32.0 s, the oracle 8.8 s in the same run).
EVAL_S_PER_TRIAL = {
    "oracle": 8.0,
    "buds": 32.0,
    "bc-stabilizer": 45.0,
    "no-restable": 29.0,
    "monolithic": 57.0,
    "buds-40demo": 32.0,
}
EVAL_WORKERS_MEASURED = 1
DEFAULT_S = {"collect": 2.0, "train": 200.0, "eval": 3.0}  # per item / model / trial, for a kind not listed


@dataclass(frozen=True)
class Estimate:
    """Expected seconds of one item and where the figure comes from (``recorded``, ``previous run``,
    ``built-in``)."""

    seconds: float
    source: str

    @property
    def reused(self) -> bool:
        return self.source == "recorded"


def _builtin(config: ReproduceConfig, item: StageItem) -> float:
    from buds.evaluation.methods import ACTING_DEMOS, demos_of

    if item.stage == "collect":
        rates = {**COLLECT_S_PER_ITEM, **COLLECT_S_PER_ITEM_BY_TASK.get(item.task, {})}
        return item.count * rates.get(item.kind, DEFAULT_S["collect"])
    if item.stage == "train" and item.kind == SELECT_KIND:  # BUDS trials per candidate
        trials = config.acting_seeds * config.n_selection_trials
        return trials * EVAL_S_PER_TRIAL["buds"] * EVAL_WORKERS_MEASURED / max(1, min(config.workers, trials))
    if item.stage == "train":
        table = TRAIN_S.get(config.preset, TRAIN_S["quick"])
        if candidate_seed(item.name) is not None:  # one of π^a's seeds: π^a's training
            return table["acting"]  # paper: not measured here, quick's as a floor
        n = acting_sets(config.demos).get(item.name)
        if item.name not in table and n is not None:
            # π^a on the first n demos: its steps are fixed, its data loading and validation grow with n; linear
            # through the 20- and 40-demo trainings.
            low, high = table["acting"], table["acting_40"]
            return low + (high - low) * (n - ACTING_DEMOS) / (DATASETS["acting_40"][1] - ACTING_DEMOS)
        return table.get(item.name, DEFAULT_S["train"])
    # An ablation (``buds+oracle-...``) or BUDS on another number of demos (``buds-<N>demo``) runs BUDS's loop:
    # BUDS's rate; the oracle on pixels runs the oracle's.
    like = "buds" if demos_of(item.kind) else "oracle" if item.kind.startswith("oracle") else item.kind.split("+")[0]
    per_trial = EVAL_S_PER_TRIAL.get(item.kind, EVAL_S_PER_TRIAL.get(like, DEFAULT_S["eval"]))
    return item.count * per_trial * EVAL_WORKERS_MEASURED / max(1, min(config.workers, item.count))


def _previous_preset(out: Path) -> str | None:
    try:
        return json.loads((out / "results.json").read_text()).get("preset")
    except (OSError, ValueError):
        return None


def _rates(config: ReproduceConfig, finished: list[tuple[StageItem, dict]]) -> dict[tuple[str, str], float]:
    """Per-item (collect), per-model (train) and per-trial (eval) seconds of the finished items, by kind."""
    same_preset = _previous_preset(config.out) == config.preset
    sums: dict[tuple[str, str], list[float]] = {}
    for item, record in finished:
        if item.stage == "train" and not same_preset:
            continue
        what = _rate_key(item)
        n = 1 if item.stage == "train" else item.count
        if item.stage in ("collect", "eval"):  # the count it was made with, which a rerun may not share
            try:
                made = json.loads(done_file(config.out, item).read_text())
                n = made.get("items") or len(made.get("trials", ())) or n
            except (OSError, ValueError):
                pass
        acc = sums.setdefault((item.stage, what), [0.0, 0.0])
        acc[0] += record["wall_s"]
        acc[1] += max(n, 1)
    return {k: s / n for k, (s, n) in sums.items() if n}


def _rate_key(item: StageItem) -> str:
    """What a like item shares: a model folder (π^a's candidates count as ``acting``, a selection as itself), a
    collection kind, a method."""
    if item.stage != "train":
        return item.kind
    if item.kind == SELECT_KIND:
        return SELECT_KIND
    return "acting" if candidate_seed(item.name) is not None else item.name


def estimate_items(config: ReproduceConfig, items: list[StageItem]) -> dict[str, Estimate]:
    """An :class:`Estimate` per item key (see the module docstring for the sources)."""
    records = {item.key: item_record(config.out, item) for item in items} if config.out.is_dir() else {}
    finished = [(item, records[item.key]) for item in items if records.get(item.key)]
    rates = _rates(config, finished)
    estimates = {}
    for item in items:
        record = records.get(item.key)
        if record is not None:
            estimates[item.key] = Estimate(record["wall_s"], "recorded")
            continue
        rate = rates.get((item.stage, _rate_key(item)))
        if rate is not None:
            estimates[item.key] = Estimate(rate * (1 if item.stage == "train" else item.count), "previous run")
        else:
            estimates[item.key] = Estimate(_builtin(config, item), "built-in")
    return estimates


def makespan(seconds: list[float], slots: int) -> float:
    """Wall seconds of jobs of these durations run ``slots`` at a time, the longest first (each starts on the
    slot that frees first)."""
    free = [0.0] * max(1, slots)
    for s in sorted(seconds, reverse=True):
        free[free.index(min(free))] += s
    return max(free)
