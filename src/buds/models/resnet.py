"""ResNet-18/34 with torchvision's exact module names, so ImageNet weights load from a local file.

No torchvision dependency: the layout (``conv1``, ``bn1``, ``layer1.0.conv1``, ..., ``layerN.0.downsample.0``,
``fc``) is rebuilt here, and :meth:`ResNet.load_pretrained` reads a torchvision state dict from disk.
"""

from __future__ import annotations

import os

import torch
from torch import nn

from buds.errors import CheckpointError

BLOCKS = {18: (2, 2, 2, 2), 34: (3, 4, 6, 3)}
WIDTHS = (64, 128, 256, 512)


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with a residual connection (torchvision's ``BasicBlock``)."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(out)) + identity)


class ResNet(nn.Module):
    """ResNet-18 or -34. Input (B, 3, H, W) float, ImageNet-normalised; ``forward`` gives (B, num_classes).

    ``features(x)`` returns the stages a decoder needs: ``[stem (B,64,H/2,W/2), layer1 (/4), layer2 (/8),
    layer3 (/16), layer4 (B,512,H/32,W/32)]``.
    """

    def __init__(self, depth: int = 18, num_classes: int = 1000, width: float = 1.0, stages: int = 4):
        super().__init__()
        if depth not in BLOCKS:
            raise ValueError(f"ResNet depth must be one of {sorted(BLOCKS)}, got {depth}")
        if not 0.0 < width <= 1.0:
            raise ValueError(f"ResNet width multiplier must be in (0, 1], got {width}")
        if stages not in (1, 2, 3, 4):
            raise ValueError(f"ResNet stages must be 1 to 4 (layer1 .. layer4 kept), got {stages}")
        # stages < 4 builds only layer1 .. layer<stages>: a shallower trunk with a larger output map (a CPU preset).
        self.depth, self.width, self.stages = depth, width, stages
        # width < 1 thins every stage (a CPU preset); width 1 is torchvision's layout, ImageNet weights load.
        self.widths = tuple(max(8, int(round(w * width))) for w in WIDTHS)
        self.conv1 = nn.Conv2d(3, self.widths[0], 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(self.widths[0])
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        in_ch = self.widths[0]
        for i, (n_blocks, width) in enumerate(zip(BLOCKS[depth][:stages], self.widths[:stages], strict=True)):
            stride = 1 if i == 0 else 2
            blocks = [BasicBlock(in_ch, width, stride)] + [BasicBlock(width, width) for _ in range(n_blocks - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
            in_ch = width
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(self.out_channels, num_classes)
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")

    @property
    def out_channels(self) -> int:
        return self.widths[self.stages - 1]

    def features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """``[stem, layer1, ..., layer<stages>]``: the stem's output and each built stage's."""
        out = [self.relu(self.bn1(self.conv1(x)))]
        y = self.maxpool(out[0])
        for i in range(1, self.stages + 1):
            y = getattr(self, f"layer{i}")(y)
            out.append(y)
        return out

    def trunk(self, x: torch.Tensor) -> torch.Tensor:
        """The convolutional trunk (no pooling, no fc): (B, 3, H, W) -> (B, 512, ceil(H/32), ceil(W/32)) with all four
        stages (``stages=3``: (B, 256, H/16, W/16), and so on)."""
        return self.features(x)[-1]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(torch.flatten(self.avgpool(self.trunk(x)), 1))

    def output_shape(self, input_shape: tuple[int, int, int]) -> tuple[int, ...]:
        """Shape of ``forward``'s output for one input of shape (3, H, W)."""
        return (self.fc.out_features,)

    def load_pretrained(self, path: str | os.PathLike, strict_fc: bool = False) -> None:
        """Load a torchvision ResNet state dict (``.safetensors``, or ``.pth`` read with ``weights_only``).

        The ``fc`` weights are skipped unless ``strict_fc`` (our heads replace the classifier).

        Raises:
            CheckpointError: the file is missing or its keys/shapes do not match this ResNet-``depth``.
        """
        state = read_state_dict(path)
        own = self.state_dict()
        skip = () if strict_fc else ("fc.weight", "fc.bias")
        missing = [k for k in own if k not in state and k not in skip]
        dropped = tuple(f"layer{i}." for i in range(self.stages + 1, 5))  # the stages this trunk does not build
        unexpected = [k for k in state if k not in own and not (dropped and k.startswith(dropped))]
        wrong = [
            f"{k}: file {tuple(state[k].shape)} vs model {tuple(own[k].shape)}"
            for k in own
            if k in state and k not in skip and state[k].shape != own[k].shape
        ]
        if missing or unexpected or wrong:
            raise CheckpointError(
                f"{path} is not a torchvision ResNet-{self.depth} state dict: "
                f"{len(missing)} missing keys {missing[:5]}, "
                f"{len(unexpected)} unexpected keys {unexpected[:5]}, "
                f"{len(wrong)} shape mismatches {wrong[:3]}"
            )
        self.load_state_dict({k: v for k, v in state.items() if k in own and k not in skip}, strict=False)


def read_state_dict(path: str | os.PathLike) -> dict[str, torch.Tensor]:
    """A state dict from ``.safetensors`` or (weights-only, no pickle code execution) ``.pth``/``.pt``."""
    if not os.path.exists(path):
        raise CheckpointError(f"{path}: no such weights file")
    try:
        if os.fspath(path).endswith(".safetensors"):
            from safetensors.torch import load_file

            return load_file(os.fspath(path))
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # any reader failure is a bad file for the user
        raise CheckpointError(f"{path}: cannot read weights ({exc})") from exc
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: holds a {type(state).__name__}, expected a state dict")
    return state


IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class ImageNormalize(nn.Module):
    """(B, 3, H, W) float in [0, 255] -> ImageNet-normalised (the form the ResNets expect)."""

    def __init__(self):
        super().__init__()
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1) * 255, persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1) * 255, persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std
