"""A stand-in for a learned π^a that acts like the clean scripted expert, from the worker's own environment (an
untrained π^a never reaches a restabilize, so its restab rollouts would give no frames). Patch it in for
``buds.collection.episode._load_actor``; ``acted`` collects every observation it acted from."""

from __future__ import annotations

import numpy as np


class ExpertLike:
    def __init__(self, acted: list):
        self.acted = acted

    def reset(self):
        from buds.parallel import state
        from buds.policy.oracle import ExpertActing

        env = state._STATE[1].envs["train"]  # the worker's environment (this process)
        self.inner = ExpertActing(env, env.task.make_actor_expert(np.random.default_rng(0)))
        self.inner.reset()

    def act(self, obs):
        self.acted.append(obs)
        return self.inner.act(obs)
