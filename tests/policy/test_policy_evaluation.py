"""A chunking policy runs through the existing evaluation methods and runtime, exactly as BC-RNN does: its
checkpoints sit in the same models folder, ``load_method`` builds their wrapper from the registry, and the
stabilize-and-act loop (``no-restable``) and the direct loop (``monolithic``) call it every acting step."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from buds.evaluation import EvalConfig, load_method, run
from buds.evaluation.evaluate import run_trial
from buds.models.chunk import ChunkConfig, ChunkNet
from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet
from buds.policy.chunk import ChunkPolicy
from buds.policy.oracle import OracleStabilizePoint
from buds.sim.env import BudsEnv
from buds.sim.task import make_task
from buds.training.checkpoint import save_checkpoint
from buds.training.config import preset_config

TASK = "workcell"
LOOP_TASK = "cut_vegetable"
SIZE = (64, 48)


def _chunk(action_dim: int) -> ChunkNet:
    net = ChunkNet(
        ChunkConfig(
            cameras=("overhead",),
            proprio_keys=("ee_pose",),
            proprio_dim=14,
            action_dim=action_dim,
            image_size=SIZE,
            encoder_width=0.25,
            chunk_size=4,
            hidden=16,
        )
    )
    # untrained, but in the range of small steps (the runtime refuses steps over its per-step bound)
    net.set_normalization(np.array([[-0.005] * action_dim, [0.005] * action_dim], np.float32), np.zeros((2, 14)))
    return net


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    root = tmp_path_factory.mktemp("models")
    parts = {
        (LOOP_TASK, "keypoint"): ("keypoint", KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=SIZE)), {}),
        (LOOP_TASK, "acting"): ("acting", _chunk(3), {"policy": "chunk"}),
        (TASK, "monolithic"): ("monolithic", _chunk(14), {"policy": "chunk"}),
    }
    for (task, folder), (kind, net, extra) in parts.items():
        out = root / task / folder
        config = preset_config(kind, "quick", data="synthetic.hdf5", out=str(out), **extra)
        save_checkpoint(out, net.eval(), config)
    return root


def _counting(monkeypatch) -> tuple[list, list]:
    calls, resets = [], []
    act, reset = ChunkPolicy.full_action, ChunkPolicy.reset
    monkeypatch.setattr(ChunkPolicy, "full_action", lambda self, obs: calls.append(1) or act(self, obs))
    monkeypatch.setattr(ChunkPolicy, "reset", lambda self: resets.append(1) or reset(self))
    return calls, resets


def test_monolithic_chunk_policy_through_buds_eval(models, monkeypatch):
    assert type(load_method("monolithic", models, make_task(TASK)).learned["monolithic"]) is ChunkPolicy
    calls, resets = _counting(monkeypatch)
    config = EvalConfig(task=TASK, method="monolithic", models=str(models), trials=1, max_steps=8, width=64, height=48)
    result = run(config)
    assert result["method"] == "monolithic", result
    assert result["trials"][0]["steps"] == 8, result["trials"][0]
    assert len(calls) == 8 and len(resets) == 1 and np.isfinite(result["mean"])


def test_acting_chunk_policy_in_the_stabilize_act_loop(models, monkeypatch):
    """``no-restable`` on Cut Vegetable (its knife is pre-grasped) with the chunking π^a; the untrained f^k is
    swapped for the oracle's so that the loop reaches its acting phase."""
    task = make_task(LOOP_TASK)
    method = load_method("no-restable", models, task)
    assert type(method.learned["acting"]) is ChunkPolicy
    learned = method.components
    method.components = lambda env, rng: dataclasses.replace(learned(env, rng), keypoint=OracleStabilizePoint(env))
    calls, resets = _counting(monkeypatch)
    env = BudsEnv(task, cameras=method.cameras(), width=64, height=48)
    try:
        result = run_trial(env, method, seed=100_000, max_steps=60)
    finally:
        env.close()
    assert result.end_cause != "exception", result.reason
    assert resets and calls, f"the loop never reached the acting phase ({result.reason})"
    assert len(calls) == sum(e.state == "act" for e in result.log.events)  # one call per acting step
