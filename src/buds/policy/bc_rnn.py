"""BC-RNN at run time: the LSTM state lives in this wrapper, cleared on ``reset()`` and every ``seq_len`` steps."""

from __future__ import annotations

import numpy as np
import torch

from buds.models.bc_rnn import BCRNN
from buds.policy.base import PolicyWrapper
from buds.policy.inputs import policy_inputs


class BCRNNPolicy(PolicyWrapper):
    """One action per step from a :class:`~buds.models.bc_rnn.BCRNN`, carrying its LSTM state between steps.

    The state is cleared every ``seq_len`` steps (robomimic's rollout horizon), matching the sequence length
    seen in training. The GMM head acts with the mean of its most likely mode (no sampling).

    Args:
        net: the loaded network (eval mode).
        dims: indices of the action kept (``None``: all).
    """

    def __init__(self, net: BCRNN, dims: slice | None = None):
        super().__init__(net, dims)
        self.horizon = int(net.config.seq_len)
        self.hidden: tuple[torch.Tensor, torch.Tensor] | None = None
        self.steps = 0

    def reset(self) -> None:
        """Forget the LSTM state (call at the start of every episode)."""
        self.hidden, self.steps = None, 0

    @torch.no_grad()
    def full_action(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """(action_dim,) float32 from ``obs["<camera>_rgb"]`` uint8 (H, W, 3) and each proprio key."""
        if self.steps % self.horizon == 0:
            self.hidden = None
        c = self.net.config
        images, proprio = policy_inputs(
            obs, c.cameras, c.image_size, c.proprio_keys, self.net.action_min.device, c.crops
        )
        action, self.hidden = self.net.predict(
            {cam: x[:, None] for cam, x in images.items()}, proprio[:, None], self.hidden
        )
        self.steps += 1
        return action[0, 0].cpu().numpy().astype(np.float32)
