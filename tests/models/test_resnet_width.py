"""A thinner ResNet (the CPU presets) keeps the architecture, and refuses torchvision weights clearly."""

import pytest
import torch

from buds.errors import CheckpointError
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
