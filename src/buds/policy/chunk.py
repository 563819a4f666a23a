"""The action-chunking policy at run time: temporal ensembling of overlapping chunks (ACT's).

Every step the network predicts a chunk of K actions from the current observation, and the wrapper queues it.
The action executed at step t averages every queued chunk's prediction for step t (up to K of them, made at
steps t-K+1 .. t) with weights ``exp(-decay * i)``, i = 0 for the oldest, as ACT does (decay 0.01 there):
older predictions weigh slightly more, so the motion stays smooth yet every new observation counts.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import torch

from buds.models.chunk import ChunkNet
from buds.policy.base import PolicyWrapper
from buds.policy.inputs import policy_inputs


def ensemble(chunks: list[np.ndarray], decay: float) -> np.ndarray:
    """The action for this step from ``chunks`` (oldest first, each (K, A); the newest made this step).

    The chunk made ``age`` steps ago contributes its row ``age``; chunks older than K-1 steps must be gone.
    """
    n = len(chunks)
    rows = np.stack([c[n - 1 - j] for j, c in enumerate(chunks)])  # j = 0 is the oldest, made n-1 steps ago
    w = np.exp(-decay * np.arange(n))
    return (w[:, None] * rows).sum(0) / w.sum()


class ChunkPolicy(PolicyWrapper):
    """One action per step from a :class:`~buds.models.chunk.ChunkNet`; the queue of recent chunks lives here.

    Args:
        net: the loaded network (eval mode).
        dims: indices of the action kept (``None``: all).
        decay: ensembling weight decay m (weights exp(-m i), i = 0 the oldest chunk); ``None``: the value the
            network was trained with (``ChunkTrainConfig.ensemble_decay``, stored beside the weights), else 0.01.
    """

    def __init__(self, net: ChunkNet, dims: slice | None = None, decay: float | None = None):
        super().__init__(net, dims)
        self.decay = float(0.01 if decay is None else decay)
        self.queue: deque[np.ndarray] = deque(maxlen=int(net.config.chunk_size))

    @classmethod
    def from_trained(cls, net: ChunkNet, train_config, dims: slice | None = None) -> ChunkPolicy:
        return cls(net, dims, decay=getattr(train_config, "ensemble_decay", None))

    def reset(self) -> None:
        """Forget every queued chunk (call at the start of every episode or segment)."""
        self.queue.clear()

    @torch.no_grad()
    def full_action(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(action_dim,) float32 from ``obs["<camera>_rgb"]`` uint8 (H, W, 3) and each proprio key."""
        c = self.net.config
        images, proprio = policy_inputs(obs, c.cameras, c.image_size, c.proprio_keys, self.net.action_min.device)
        self.queue.append(self.net.predict(images, proprio)[0].cpu().numpy().astype(np.float64))
        return ensemble(list(self.queue), self.decay).astype(np.float32)
