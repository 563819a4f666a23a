"""A keypoint from a broken heatmap is NaN (refused at run time), never a finite corner pixel."""

import numpy as np
import torch

from buds.models.heatmap import gaussian_heatmap, heatmap_peak


def test_peak_of_a_gaussian_and_nan_for_a_non_finite_heatmap():
    target = torch.tensor([[10.3, 7.6], [20.0, 5.5]])
    logits = torch.logit(gaussian_heatmap(target, (16, 32), 2.0).clamp(1e-6, 1 - 1e-6))
    logits[1, 3, 4] = float("nan")
    uv = heatmap_peak(logits).numpy()
    np.testing.assert_allclose(uv[0], [10.3, 7.6], atol=0.05)
    assert np.isnan(uv[1]).all()
