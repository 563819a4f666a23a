"""A thinner ResNet (the CPU presets) keeps the architecture, and refuses torchvision weights clearly."""

import pytest
import torch

from buds.errors import CheckpointError, ConfigError
from buds.models.heatmap import HeatmapConfig
from buds.models.resnet import ResNet


def test_width_multiplier_thins_every_stage_and_keeps_the_layout(tmp_path):
    full, thin = ResNet(18), ResNet(18, width=0.25)
    assert thin.widths == (16, 32, 64, 128) and thin.out_channels == 128
    assert list(full.state_dict()) == list(thin.state_dict())
    assert thin.trunk(torch.zeros(1, 3, 48, 64)).shape == (1, 128, 2, 2)
    assert sum(p.numel() for p in thin.parameters()) < sum(p.numel() for p in full.parameters()) / 10
    path = tmp_path / "resnet18.safetensors"
    from safetensors.torch import save_file

    save_file({k: v.contiguous() for k, v in full.state_dict().items()}, str(path))
    with pytest.raises(CheckpointError, match="shape mismatches"):
        thin.load_pretrained(path)
    with pytest.raises(ValueError, match="width"):
        ResNet(18, width=1.5)


def test_fewer_stages_keep_the_first_layers_and_a_larger_map(tmp_path):
    full, short = ResNet(18), ResNet(18, stages=2)
    x = torch.rand(2, 3, 48, 64)
    assert short.out_channels == 128 and not hasattr(short, "layer3") and not hasattr(short, "layer4")
    assert short.trunk(x).shape == (2, 128, 6, 8)  # layer2's 1/8 map instead of layer4's 2x2
    # torchvision's weights load into the layers that remain; the dropped stages' keys are not an error
    path = tmp_path / "resnet18.safetensors"
    from safetensors.torch import save_file

    save_file({k: v.contiguous() for k, v in full.state_dict().items()}, str(path))
    short.load_pretrained(path)
    assert torch.equal(short.layer2[1].conv2.weight, full.layer2[1].conv2.weight)
    with pytest.raises(ValueError, match="stages"):
        ResNet(18, stages=5)


def test_policy_encoder_stages_reach_the_model_and_are_checked():
    from buds.errors import ConfigError
    from buds.models.bc_rnn import BCRNN, BCRNNConfig
    from buds.training.config import preset_config

    model = BCRNN(
        BCRNNConfig(cameras=("wrist",), image_size=(64, 48), encoder_width=0.25, encoder_stages=2, head="deterministic")
    )
    assert model.encoders["wrist"].pool.nets.in_channels == 32  # layer2 at width 0.25
    out, _ = model({"wrist": torch.rand(1, 2, 3, 48, 64) * 255}, torch.zeros(1, 2, 3))
    assert out.shape == (1, 2, 3)
    with pytest.raises(ConfigError, match="encoder_stages"):
        preset_config("acting", "quick", data="x.hdf5", out="o", encoder_stages=0)


def test_a_thinner_heatmap_net_scales_backbone_and_decoder_and_keeps_the_output():
    from buds.errors import ConfigError
    from buds.models.heatmap import HeatmapConfig, KeypointHeatmapNet

    full = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(128, 96)))
    thin = KeypointHeatmapNet(HeatmapConfig(depth=18, image_size=(128, 96), width=0.5))
    assert thin.backbone.widths == (32, 64, 128, 256)
    assert [b.conv[0].out_channels for b in thin.up] == [128, 64, 32, 16]
    assert list(full.state_dict()) == list(thin.state_dict())  # the same layout, thinner tensors
    assert sum(p.numel() for p in thin.parameters()) < sum(p.numel() for p in full.parameters()) / 3
    assert thin(torch.rand(2, 3, 96, 128) * 255).shape == (2, 96, 128)
    with pytest.raises(ConfigError, match="width"):
        HeatmapConfig(width=0.0)


@pytest.mark.parametrize("channels", [(64, 32, 0, 8), (64, 32, 16), ("a", 1, 1, 1), None])
def test_heatmap_config_refuses_bad_decoder_channels(channels):
    """A hand-built config with a bad decoder fails with a ConfigError naming the field, not inside torch."""
    with pytest.raises(ConfigError, match=r"HeatmapConfig\.decoder_channels.*four channel counts"):
        HeatmapConfig(depth=18, image_size=(64, 48), decoder_channels=channels)


def test_heatmap_config_takes_decoder_channels_as_a_list():
    """config.json stores the tuple as a JSON list; it comes back as ints."""
    assert HeatmapConfig(depth=18, image_size=(64, 48), decoder_channels=[8.0, 4, 4, 2]).decoder_channels == (
        8,
        4,
        4,
        2,
    )
