"""``buds check-task``: does the stabilizer genuinely matter? The scripted actor under four stabilizer conditions."""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass

import numpy as np

from buds.errors import ConfigError, UnknownNameError
from buds.runtime.scripted import CONDITIONS, run_scripted_episode


@dataclass(frozen=True)
class CheckTaskConfig:
    """Args of :func:`run`: task name, variant, task options (``start``), trials per condition, first seed."""

    task: str
    variant: str = "train"
    start: str | None = None
    trials: int = 20
    seed: int = 0
    conditions: tuple[str, ...] = CONDITIONS
    workers: int = 1
    noise: float = 0.0

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ConfigError(f"CheckTaskConfig.trials={self.trials} must be ≥ 1")
        if self.workers < 1:
            raise ConfigError(f"CheckTaskConfig.workers={self.workers} must be ≥ 1")
        for c in self.conditions:
            if c not in CONDITIONS:
                raise UnknownNameError("stabilizer condition", c, CONDITIONS)


def _trial(args: tuple[CheckTaskConfig, str, int]) -> tuple[str, int, float]:
    from buds.sim.env import BudsEnv

    config, condition, seed = args
    env = BudsEnv(config.task, variant=config.variant, cameras=(), depth=False, start=config.start)
    try:
        env.reset(seed=seed)
        expert = env.task.make_actor_expert(np.random.default_rng(seed + 7919), noise=config.noise)
        result = run_scripted_episode(env, condition, expert)
        return condition, seed, result.progress
    finally:
        env.close()


def run(config: CheckTaskConfig, progress_bar: bool = True) -> dict:
    """Run ``trials`` seeded episodes per condition; returns the JSON-ready summary."""
    from buds.sim.task import make_task

    make_task(config.task, variant=config.variant, start=config.start)  # validate names before forking
    jobs = [(config, c, config.seed + i) for c in config.conditions for i in range(config.trials)]
    results: list[tuple[str, int, float]] = []
    bar = None
    if progress_bar:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc=f"check-task {config.task}", unit="episode")
    if config.workers == 1:
        for job in jobs:
            results.append(_trial(job))
            bar and bar.update()
    else:
        with mp.get_context("spawn").Pool(config.workers) as pool:
            for r in pool.imap_unordered(_trial, jobs):
                results.append(r)
                bar and bar.update()
    if bar:
        bar.close()
    out = {"task": config.task, "variant": config.variant, "trials": config.trials, "conditions": {}}
    if config.start is not None:
        out["start"] = config.start
    for c in config.conditions:
        progress = [p for cond, _, p in sorted(results, key=lambda r: r[1]) if cond == c]
        out["conditions"][c] = {
            "mean": float(np.mean(progress)),
            "std": float(np.std(progress)),
            "progress": progress,
        }
    return out
