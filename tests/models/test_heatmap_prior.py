"""The heatmap head starts at its targets' mean value (the prior bias), not at sigmoid(0) = 0.5 everywhere."""

import torch

from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet, gaussian_heatmap, prior_logit


def test_the_output_bias_starts_at_the_logit_of_a_target_pixels_mean():
    for config in (
        HeatmapConfig(depth=18, image_size=(128, 96)),
        HeatmapConfig(depth=18, image_size=(64, 64), sigma=2.0),
    ):
        w, h = config.image_size
        target = gaussian_heatmap(torch.tensor([[w / 2, h / 2]]), (h, w), config.sigma_px)
        assert abs(torch.sigmoid(torch.tensor(prior_logit(config))).item() / target.mean().item() - 1) < 0.01
        net = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=config.image_size, sigma=config.sigma, width=0.25))
        assert abs(net.head[-1].bias.item() - prior_logit(config)) < 1e-5 and prior_logit(config) < -5
        with torch.no_grad():
            start = torch.sigmoid(net(torch.rand(2, 3, h, w) * 255)).mean().item()
        assert start < 0.05  # near the prior, far from 0.5
