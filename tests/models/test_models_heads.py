"""Heatmap model, restab classifier and BC-RNN: output shapes, one-batch overfitting, runtime behaviour."""

import numpy as np
import pytest
import torch

from buds.models import (
    BCRNN,
    BCRNNConfig,
    ClassifierConfig,
    HeatmapConfig,
    KeypointHeatmapNet,
    RestabClassifier,
    gaussian_heatmap,
    heatmap_peak,
    heatmap_sigma,
)
from buds.policy.bc_rnn import BCRNNPolicy

SIZE = (64, 48)  # (W, H)


def _overfit(model, loss_fn, steps=40, lr=1e-3):
    torch.manual_seed(0)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    model.train()
    first = None
    for _ in range(steps):
        loss = loss_fn()
        opt.zero_grad()
        loss.backward()
        opt.step()
        first = loss.item() if first is None else first
    return first, loss_fn().item()


def _images(n, g):
    return torch.rand(n, 3, SIZE[1], SIZE[0], generator=g) * 255


def test_heatmap_sigma_scales_with_width():
    assert heatmap_sigma(640) == 8.0 and heatmap_sigma(160) == 2.0


def test_heatmap_peak_is_subpixel():
    kp = torch.tensor([[10.3, 20.7], [40.9, 5.2]])
    logits = torch.logit(gaussian_heatmap(kp, (48, 64), 3.0).clamp(1e-6, 1 - 1e-6))
    assert torch.allclose(heatmap_peak(logits), kp, atol=0.05)


def test_heatmap_model_shape_and_overfit():
    g = torch.Generator().manual_seed(0)
    model = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=SIZE))
    x, kp = _images(4, g), torch.tensor([[10.0, 10.0], [50.0, 30.0], [32.0, 24.0], [5.0, 40.0]])
    assert model(x).shape == (4, *model.output_shape((3, SIZE[1], SIZE[0]))) == (4, 48, 64)
    first, last = _overfit(model, lambda: model.loss(x, kp), steps=40)
    assert last < first / 3  # it starts at the targets' mean (the prior bias), so far below 0.69
    model.eval()
    pred = model.predict(x.permute(0, 2, 3, 1).numpy().astype(np.uint8))
    assert pred.shape == (4, 2)
    np.testing.assert_allclose(pred, kp.numpy(), atol=1.0)  # the four points learnt to the pixel


def test_classifier_shape_and_overfit():
    g = torch.Generator().manual_seed(0)
    model = RestabClassifier(ClassifierConfig(depth=18, cameras=("overhead", "side"), image_size=SIZE))
    x = torch.rand(4, 2, 3, SIZE[1], SIZE[0], generator=g) * 255
    y = torch.tensor([0.0, 1.0, 0.0, 1.0])
    assert model(x).shape == (4, *model.output_shape())
    first, last = _overfit(model, lambda: model.loss(x, y), steps=30)
    assert last < first / 10
    model.eval()
    p = model.predict({"overhead": np.zeros((48, 64, 3), np.uint8), "side": np.zeros((96, 128, 3), np.uint8)})
    assert 0.0 <= p <= 1.0


BC_SIZE = (64, 48)


def _bc_batch(g, b=2, t=3):
    images = {c: torch.rand(b, t, 3, BC_SIZE[1], BC_SIZE[0], generator=g) * 255 for c in ("overhead", "wrist")}
    return images, torch.rand(b, t, 3, generator=g), torch.rand(b, t, 14, generator=g) * 2 - 0.5


@pytest.mark.slow
@pytest.mark.parametrize("head", ["deterministic", "gmm"])
def test_bc_rnn_shape_and_overfit(head):
    g = torch.Generator().manual_seed(0)
    cfg = BCRNNConfig(image_size=BC_SIZE, action_dim=14, rnn_hidden=64, seq_len=4, head=head, num_modes=2)
    model = BCRNN(cfg)
    images, proprio, actions = _bc_batch(g)
    model.set_normalization(actions.reshape(-1, 14).numpy(), proprio.reshape(-1, 3).numpy())
    pred, hidden = model.predict(images, proprio)
    assert pred.shape == (2, 3, *model.output_shape()) == (2, 3, 14)
    assert hidden[0].shape == (2, 2, 64)
    first, last = _overfit(model, lambda: model.loss(images, proprio, actions), steps=60)
    if head == "deterministic":
        assert last < first / 10
    else:  # negative log-likelihood: falls from positive to far below zero
        assert last < first - 10
    if head == "deterministic":
        model.eval()
        mse = ((model.predict(images, proprio)[0] - actions) ** 2).mean()
        assert mse < 0.05


def test_bc_rnn_act_reset_and_normalization():
    g = torch.Generator().manual_seed(0)
    model = BCRNN(BCRNNConfig(image_size=SIZE, rnn_hidden=32, seq_len=5)).eval()
    actions = np.array([[0.0, -2.0, 10.0], [1.0, 2.0, 30.0]], np.float32)
    model.set_normalization(actions, np.zeros((2, 3), np.float32))
    norm = model.normalize_actions(torch.as_tensor(actions))
    assert torch.allclose(norm, torch.tensor([[-1.0] * 3, [1.0] * 3]))
    assert torch.allclose(model.unnormalize_actions(norm), torch.as_tensor(actions))
    obs = [
        {
            "overhead_rgb": (torch.rand(48, 64, 3, generator=g) * 255).byte().numpy(),
            "wrist_rgb": (torch.rand(48, 64, 3, generator=g) * 255).byte().numpy(),
            "ee_pose": torch.rand(3, generator=g).numpy(),
        }
        for _ in range(4)
    ]
    policy = BCRNNPolicy(model)  # the LSTM state lives in the run-time wrapper, not in the network
    policy.reset()
    first = [policy.act(o) for o in obs]
    assert first[0].shape == (3,) and first[0].dtype == np.float32
    assert not np.allclose(first[0], first[1]) or not np.allclose(first[1], first[2])
    assert policy.hidden is not None
    policy.reset()
    assert policy.hidden is None
    again = [policy.act(o) for o in obs]
    np.testing.assert_allclose(np.stack(first), np.stack(again), atol=1e-6)
    # without reset the hidden state carries over, so the same obs sequence gives different actions
    carried = [policy.act(o) for o in obs]
    assert not np.allclose(np.stack(first), np.stack(carried))
