"""ResNets match torchvision's published state-dict layout and load such a file."""

import pytest
import torch
from safetensors.torch import save_file

from buds.errors import CheckpointError
from buds.models import ResNet


def _bn(prefix, c):
    return {f"{prefix}.{n}": (c,) for n in ("weight", "bias", "running_mean", "running_var")} | {
        f"{prefix}.num_batches_tracked": ()
    }


def torchvision_layout(blocks):
    """Keys and shapes of torchvision.models.resnet{18,34}().state_dict(), written out from its source."""
    layout = {"conv1.weight": (64, 3, 7, 7), **_bn("bn1", 64)}
    in_ch = 64
    for i, (n, c) in enumerate(zip(blocks, (64, 128, 256, 512), strict=True)):
        for b in range(n):
            p = f"layer{i + 1}.{b}"
            layout[f"{p}.conv1.weight"] = (c, in_ch if b == 0 else c, 3, 3)
            layout |= _bn(f"{p}.bn1", c)
            layout[f"{p}.conv2.weight"] = (c, c, 3, 3)
            layout |= _bn(f"{p}.bn2", c)
            if b == 0 and i > 0:
                layout[f"{p}.downsample.0.weight"] = (c, in_ch, 1, 1)
                layout |= _bn(f"{p}.downsample.1", c)
        in_ch = c
    layout["fc.weight"], layout["fc.bias"] = (1000, 512), (1000,)
    return layout


@pytest.mark.parametrize("depth,blocks", [(18, (2, 2, 2, 2)), (34, (3, 4, 6, 3))])
def test_state_dict_matches_torchvision(depth, blocks):
    expected = torchvision_layout(blocks)
    got = {k: tuple(v.shape) for k, v in ResNet(depth).state_dict().items()}
    assert list(got) == list(expected)  # same keys in the same order
    assert got == expected
    assert len(expected) == {18: 122, 34: 218}[depth]


def test_load_pretrained_from_torchvision_layout_file(tmp_path):
    g = torch.Generator().manual_seed(0)
    state = {k: torch.randn(s, generator=g) if s else torch.tensor(3) for k, s in torchvision_layout((2,) * 4).items()}
    path = tmp_path / "resnet18.safetensors"
    save_file(state, str(path))
    model = ResNet(18)
    model.load_pretrained(path)
    assert torch.equal(model.layer3[0].downsample[0].weight, state["layer3.0.downsample.0.weight"])
    torch.save(state, tmp_path / "resnet18.pth")
    ResNet(18).load_pretrained(tmp_path / "resnet18.pth")  # read with weights_only=True
    with pytest.raises(CheckpointError, match="ResNet-34"):
        ResNet(34).load_pretrained(path)
    with pytest.raises(CheckpointError, match="no such"):
        ResNet(18).load_pretrained(tmp_path / "missing.pth")


def test_output_shape_and_trunk():
    model = ResNet(18).eval()
    x = torch.rand(2, 3, 48, 64) * 255
    assert model(x).shape == (2, *model.output_shape((3, 48, 64)))
    assert model.trunk(x).shape == (2, 512, 2, 2)
