"""The action-chunking policy: the network's chunk shape and one-batch overfit, the training windows, and the
run-time temporal ensembling (weights, queue length, reset) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from buds.data.episodes import read_episodes
from buds.data.synthetic import write_episodes
from buds.errors import ConfigError
from buds.models.chunk import ChunkConfig, ChunkNet
from buds.policy.chunk import ChunkPolicy, ensemble
from buds.training.chunk import ChunkWindows, chunk_loss
from buds.training.config import preset_config

SIZE = (64, 48)


class ScriptedChunks(ChunkNet):
    """Predicts the chunk ``10 * t + [0, 1, ..., K-1]`` (every action entry alike) when ``ee_pose[0] = t``."""

    def predict(self, images, proprio):
        t = proprio[:, :1, None]
        return 10 * t + torch.arange(self.config.chunk_size, dtype=torch.float32)[None, :, None].expand(
            len(proprio), -1, self.config.action_dim
        )


def _scripted(k: int = 3) -> ChunkNet:
    return ScriptedChunks(ChunkConfig(cameras=(), proprio_keys=("ee_pose",), proprio_dim=1, action_dim=2, chunk_size=k))


def _obs(t: float) -> dict:
    return {"ee_pose": np.array([t], np.float32)}


def test_temporal_ensembling_weights_the_oldest_prediction_most():
    m = 0.5
    policy = ChunkPolicy(_scripted(3), decay=m)
    policy.reset()
    w = np.exp(-m * np.arange(3))
    # step 0: only chunk 0 (row 0); step 1: chunk 0 row 1 = 1 (oldest), chunk 1 row 0 = 10
    assert policy.act(_obs(0)) == pytest.approx([0.0, 0.0])
    assert policy.act(_obs(1))[0] == pytest.approx((w[0] * 1 + w[1] * 10) / w[:2].sum())
    assert policy.act(_obs(2))[0] == pytest.approx((w[0] * 2 + w[1] * 11 + w[2] * 20) / w.sum())
    # step 3: chunk 0 has run out (K = 3): chunks 1, 2, 3 give rows 2, 1, 0
    assert policy.act(_obs(3))[0] == pytest.approx((w[0] * 12 + w[1] * 21 + w[2] * 30) / w.sum())
    assert len(policy.queue) == 3
    policy.reset()
    assert len(policy.queue) == 0
    assert policy.act(_obs(7)) == pytest.approx([70.0, 70.0])  # a fresh episode sees only its own chunk


def test_ensemble_with_no_decay_is_the_plain_mean_and_the_decay_comes_from_training(tmp_path):
    chunks = [np.full((3, 1), 1.0) * np.arange(3)[:, None] + 10 * j for j in range(3)]  # rows 2, 1, 0 used
    assert ensemble(chunks, 0.0)[0] == pytest.approx((2 + 11 + 20) / 3)
    assert ensemble(chunks[-1:], 5.0)[0] == pytest.approx(20.0)
    config = preset_config("acting", "quick", data="x", out="y", policy="chunk", ensemble_decay=0.3)
    assert ChunkPolicy.from_trained(_scripted(), config).decay == pytest.approx(0.3)
    assert ChunkPolicy(_scripted()).decay == pytest.approx(0.01)  # ACT's m
    with pytest.raises(ConfigError, match="ensemble_decay=-1"):
        preset_config("acting", "quick", data="x", out="y", policy="chunk", ensemble_decay=-1)


def test_chunk_windows_hold_one_observation_and_the_next_k_actions(tmp_path):
    path = write_episodes(tmp_path / "ep.hdf5", episodes=2, steps=5, size=SIZE)
    eps = read_episodes(path)
    windows = ChunkWindows(eps, ("overhead",), ("ee_pose",), 3, SIZE)
    assert len(windows) == 10
    item = windows[3]  # episode 0, steps 3, 4 and one padded step
    assert item["images"]["overhead"].shape == (3, SIZE[1], SIZE[0]) and item["proprio"].shape == (3,)
    np.testing.assert_array_equal(item["actions"].numpy(), eps[0].actions[[3, 4, 4]])
    assert item["mask"].tolist() == [True, True, False]
    np.testing.assert_allclose(item["proprio"].numpy(), eps[0].obs["ee_pose"][3])


def test_chunk_net_shape_and_overfits_one_batch():
    g = torch.Generator().manual_seed(0)
    config = ChunkConfig(
        cameras=("overhead",), proprio_dim=3, action_dim=4, image_size=SIZE, encoder_width=0.25, chunk_size=5, hidden=64
    )
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(0)
        net = ChunkNet(config)
    batch = {
        "images": {"overhead": torch.rand(4, 3, SIZE[1], SIZE[0], generator=g) * 255},
        "proprio": torch.rand(4, 3, generator=g),
        "actions": torch.rand(4, 5, 4, generator=g) * 2 - 1,
        "mask": torch.ones(4, 5, dtype=torch.bool),
    }
    net.set_normalization(batch["actions"].reshape(-1, 4).numpy(), batch["proprio"].numpy())
    assert net.predict(batch["images"], batch["proprio"]).shape == (4, *net.output_shape()) == (4, 5, 4)
    optimizer = torch.optim.Adam(net.parameters(), lr=3e-3)
    losses = []
    for _ in range(80):
        loss = chunk_loss(net, batch, "mse")
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10
    # masked steps do not count: a wrong target there leaves the loss unchanged
    masked = {**batch, "mask": batch["mask"].clone()}
    masked["mask"][:, -1] = False
    wrong = {**masked, "actions": masked["actions"].clone()}
    wrong["actions"][:, -1] += 5.0
    assert chunk_loss(net, masked).item() == pytest.approx(chunk_loss(net, wrong).item())
    assert not math.isclose(
        chunk_loss(net, batch).item(), chunk_loss(net, {**batch, "actions": wrong["actions"]}).item()
    )


def test_chunk_config_is_checked():
    with pytest.raises(ConfigError, match="chunk_size=0"):
        ChunkConfig(chunk_size=0)
    with pytest.raises(ConfigError, match="would see nothing"):
        ChunkConfig(cameras=(), proprio_dim=0)
    with pytest.raises(ConfigError, match="ChunkTrainConfig.chunk_size=0"):
        preset_config("acting", "quick", data="x", out="y", policy="chunk", chunk_size=0)
    with pytest.raises(ConfigError, match="loss='huber'"):
        preset_config("acting", "quick", data="x", out="y", policy="chunk", loss="huber")
