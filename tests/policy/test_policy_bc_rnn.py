"""BC-RNN's run-time wrapper: the LSTM state lives in :class:`BCRNNPolicy`, and acting is unchanged.

``_reference_act`` is ``BCRNN.act`` as it was when the state lived inside the network (git 3f0def6); the wrapper
must give bit-identical actions on a fixed network and observation sequence, across the ``seq_len`` horizon.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from buds import keys
from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.models.image import to_tensor
from buds.policy.bc_rnn import BCRNNPolicy

SIZE = (64, 48)
CONFIGS = {
    "deterministic": BCRNNConfig(image_size=SIZE, rnn_hidden=32, seq_len=5, head="deterministic", encoder_width=0.25),
    "gmm": BCRNNConfig(
        cameras=("overhead",),
        proprio_keys=("ee_pose", "tcp_offset"),
        proprio_dim=6,
        image_size=SIZE,
        rnn_hidden=16,
        rnn_layers=1,
        seq_len=4,
        head="gmm",
        num_modes=3,
        encoder_width=0.25,
    ),
}


def _reference_act(net: BCRNN, observations: list[dict]) -> np.ndarray:
    """The former ``BCRNN.reset()`` then ``BCRNN.act(obs)`` for each observation, line by line."""
    hidden, steps, out = None, 0, []
    with torch.no_grad():
        for obs in observations:
            if steps % net.config.seq_len == 0:
                hidden = None
            device = net.action_min.device
            images = {
                cam: to_tensor(obs[keys.image_key(cam)], net.config.image_size)[None].to(device)
                for cam in net.config.cameras
            }
            parts = [np.asarray(obs[k], dtype=np.float32).reshape(-1) for k in net.config.proprio_keys]
            proprio = torch.as_tensor(np.concatenate(parts) if parts else np.zeros(0, np.float32), device=device)
            action, hidden = net.predict(images, proprio.view(1, 1, -1), hidden)
            steps += 1
            out.append(action[0, 0].cpu().numpy().astype(np.float32))
    return np.stack(out)


def _observations(n: int) -> list[dict]:
    g = torch.Generator().manual_seed(0)
    return [
        {
            "overhead_rgb": (torch.rand(48, 64, 3, generator=g) * 255).byte().numpy(),
            "wrist_rgb": (torch.rand(48, 64, 3, generator=g) * 255).byte().numpy(),
            "ee_pose": torch.rand(3, generator=g).numpy(),
            "tcp_offset": torch.rand(3, generator=g).numpy(),
        }
        for _ in range(n)
    ]


def _net(head: str) -> BCRNN:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(1)
        net = BCRNN(CONFIGS[head]).eval()
    # spread the statistics so normalisation matters
    net.set_normalization(
        np.array([[-1, -2, 0], [1, 2, 5]], np.float32),
        np.random.default_rng(0).random((8, 6))[:, : net.config.proprio_dim],
    )
    return net


@pytest.mark.parametrize("head", sorted(CONFIGS))
def test_wrapper_acts_exactly_as_the_former_in_network_state(head):
    net, obs = _net(head), _observations(11)  # 11 steps cross the seq_len horizon twice
    reference = _reference_act(net, obs)
    policy = BCRNNPolicy(net)
    policy.reset()
    np.testing.assert_array_equal(np.stack([policy.act(o) for o in obs]), reference)
    # the horizon really clears the state: step seq_len acts like a fresh episode from the same observation
    policy.reset()
    k = net.config.seq_len
    after = np.stack([policy.act(o) for o in obs[:k] + [obs[0]]])
    np.testing.assert_array_equal(after[k], reference[0])


def test_the_network_holds_no_run_time_state():
    net, obs = _net("deterministic"), _observations(3)
    before = {k: v.clone() for k, v in net.state_dict().items()}
    a, b = BCRNNPolicy(net), BCRNNPolicy(net)
    a.reset()
    b.reset()
    a.act(obs[0])
    a.act(obs[1])
    assert a.hidden is not None and a.steps == 2 and b.hidden is None
    # b starts fresh although a shares its network: the state is the wrapper's
    np.testing.assert_array_equal(b.act(obs[2]), BCRNNPolicy(net).act(obs[2]))
    assert not hasattr(net, "_hidden") and not hasattr(net, "act")
    assert all(torch.equal(before[k], v) for k, v in net.state_dict().items())
    a.reset()
    assert a.hidden is None and a.steps == 0
