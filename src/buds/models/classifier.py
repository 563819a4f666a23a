"""Restabilizing classifier f^r: camera images -> one logit, "a new stabilizing point is needed".

Its inputs are the cameras' images and, optionally, windows of static cameras' images centred on the stabilizer's
TCP (:data:`buds.models.image.PointCrop`), located through the camera's calibration, which the config stores, and
the arms' TCP offset (:func:`buds.keys.tcp_offset`: where the actor is relative to the stabilizer).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from buds import keys
from buds.errors import ConfigError
from buds.geometry.camera import CameraInfo
from buds.models.image import check_point_crops, crop_around, point_crop_name, to_tensor
from buds.models.resnet import ImageNormalize, ResNet


@dataclass(frozen=True)
class ClassifierConfig:
    """Architecture of :class:`RestabClassifier`. ``image_size`` is (W, H) of the model input.

    ``point_crops`` adds an input per entry, cut around the ``stabilizer_arm``'s TCP in that camera's image;
    ``calibration`` holds each such camera's :meth:`~buds.geometry.camera.CameraInfo.to_dict` (the rig the data
    was recorded on). ``tcp_offset`` adds the arms' TCP offset (:func:`buds.keys.tcp_offset` of the ``ee_pose``)
    through a small MLP beside the pooled image features.
    """

    depth: int = 34
    cameras: tuple[str, ...] = ("overhead", "side")
    image_size: tuple[int, int] = (640, 480)
    width: float = 1.0  # ResNet width multiplier (1 = torchvision's layout)
    point_crops: tuple = ()
    calibration: tuple = ()  # ((camera, CameraInfo.to_dict()), ...) of the point crops' cameras
    stabilizer_arm: str = "left"
    tcp_offset: bool = False

    def __post_init__(self):
        object.__setattr__(self, "point_crops", check_point_crops(self.point_crops, "ClassifierConfig.point_crops"))
        object.__setattr__(self, "calibration", tuple((str(c), dict(d)) for c, d in self.calibration))
        missing = sorted({c for c, _, _ in self.point_crops} - {c for c, _ in self.calibration})
        if missing:
            raise ConfigError(
                f"ClassifierConfig.point_crops: no calibration of {missing}; a point crop needs its camera's "
                "calibration (restab sets record it since the fourteenth pass: collect the set again)"
            )
        if self.point_crops and self.stabilizer_arm not in keys.ARMS:
            raise ConfigError(f"ClassifierConfig.stabilizer_arm={self.stabilizer_arm!r}; allowed: {keys.ARMS}")
        if self.depth not in (18, 34):
            raise ConfigError(f"ClassifierConfig.depth={self.depth}; allowed: 18 or 34")
        if not 0.0 < self.width <= 1.0:
            raise ConfigError(f"ClassifierConfig.width={self.width}; allowed: (0, 1]")
        if not self.cameras:
            raise ConfigError("ClassifierConfig.cameras is empty; name at least one camera")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"ClassifierConfig.image_size={self.image_size}; need (W, H) with both >= 32")

    @property
    def inputs(self) -> tuple[str, ...]:
        """The input names, in the order the network reads them: the cameras, then the point crops."""
        return (*self.cameras, *(point_crop_name(c) for c, _, _ in self.point_crops))


def stabilizer_pixels(config: ClassifierConfig, camera: str, ee_pose: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of the stabilizer's TCP in ``camera``'s image, from ``ee_pose`` (N, 14) (or (14,)); NaN where
    the TCP is behind the camera."""
    info = CameraInfo.from_dict(camera, dict(config.calibration)[camera])
    tcp = np.asarray(ee_pose, float).reshape(-1, 14)[:, keys.arm_slice(config.stabilizer_arm)][:, :3]
    uv, z = info.project(tcp)
    uv[z <= 0] = np.nan
    return uv


def input_views(config: ClassifierConfig, images: dict[str, np.ndarray], ee_pose: np.ndarray | None) -> list:
    """uint8 (N, h, w, 3) per input of ``config.inputs``, at their own size (the caller resizes them to
    ``config.image_size``): each camera's images ``images[camera]`` (N, H, W, 3), then each point crop, cut from
    its camera's images around the stabilizer's TCP.

    Raises:
        ConfigError: point crops without ``ee_pose``, or a crop's camera image at another size than calibrated.
    """
    views = [images[c] for c in config.cameras]
    if config.point_crops and ee_pose is None:
        raise ConfigError("this f^r reads crops around the stabilizer's TCP; its input needs the ee_pose")
    for camera, fw, fh in config.point_crops:
        frames, calib = images[camera], dict(config.calibration)[camera]
        if (frames.shape[2], frames.shape[1]) != (calib["width"], calib["height"]):
            raise ConfigError(
                f"{camera} images are {frames.shape[2]}x{frames.shape[1]}, its calibration "
                f"{calib['width']}x{calib['height']}; record at the size f^r was trained on"
            )
        crops = crop_around(frames, stabilizer_pixels(config, camera, ee_pose), (fw, fh))
        views.append(crops)
    return views


OFFSET_SCALE_M = 0.1  # the TCP offset enters as metres / this: order one over a workcell's reach
OFFSET_FEATURES = 64


def offset_input(config: ClassifierConfig, ee_pose: np.ndarray | None) -> np.ndarray | None:
    """float32 (N, 3): the TCP offsets of ``ee_pose`` (N, 14) where ``config.tcp_offset`` is set, else ``None``.

    Raises:
        ConfigError: ``config.tcp_offset`` without ``ee_pose``.
    """
    if not config.tcp_offset:
        return None
    if ee_pose is None:
        raise ConfigError("this f^r reads the arms' TCP offset; its input needs the ee_pose")
    return keys.tcp_offset(np.asarray(ee_pose, np.float32).reshape(-1, 14))


class RestabClassifier(nn.Module):
    """Images (B, N_in, 3, H, W) float in [0, 255] (and, with ``config.tcp_offset``, offsets (B, 3) in m) -> logits
    (B,), the inputs in ``config.inputs`` order. One ResNet shared by the inputs; the pooled features of each (and
    the offset's MLP features) are concatenated and mapped to one logit.

    ``threshold`` (a buffer, saved with the weights) is the probability at which the classifier fires at run
    time; training sets it to the value that maximises F1 on the validation episodes (0.5 until then).
    """

    def __init__(self, config: ClassifierConfig):
        super().__init__()
        self.config = config
        self.normalize = ImageNormalize()
        self.backbone = ResNet(config.depth, width=config.width)
        del self.backbone.fc
        extra = OFFSET_FEATURES if config.tcp_offset else 0
        self.offset = (
            nn.Sequential(nn.Linear(3, extra), nn.ReLU(), nn.Linear(extra, extra), nn.ReLU()) if extra else None
        )
        self.fc = nn.Linear(self.backbone.out_channels * len(config.inputs) + extra, 1)
        self.register_buffer("threshold", torch.tensor(0.5))

    def output_shape(self, input_shape: tuple[int, ...] | None = None) -> tuple[()]:
        """One logit per sample: ``forward`` returns (B,)."""
        return ()

    def forward(self, images: torch.Tensor, offset: torch.Tensor | None = None) -> torch.Tensor:
        b, n = images.shape[:2]
        feats = self.backbone.trunk(self.normalize(images.flatten(0, 1)))
        feats = feats.mean(dim=(2, 3)).reshape(b, n * self.backbone.out_channels)
        if self.offset is not None:
            if offset is None:
                raise ConfigError("this f^r reads the arms' TCP offset; pass offset (B, 3) in m")
            feats = torch.cat([feats, self.offset(offset.float() / OFFSET_SCALE_M)], dim=1)
        return self.fc(feats)[:, 0]

    def loss(self, images: torch.Tensor, labels: torch.Tensor, offset: torch.Tensor | None = None) -> torch.Tensor:
        return nn.functional.binary_cross_entropy_with_logits(self(images, offset), labels.float())

    @torch.no_grad()
    def predict(self, images: dict[str, np.ndarray], ee_pose: np.ndarray | None = None) -> float:
        """Runtime: ``images[camera]`` uint8 (H, W, 3) (and the ``ee_pose`` (14,) where the config has point
        crops or the TCP offset) -> probability that restabilizing is needed."""
        device = next(self.parameters()).device
        views = input_views(self.config, {c: im[None] for c, im in images.items()}, ee_pose)
        x = torch.stack([to_tensor(v[0], self.config.image_size)[0] for v in views])
        offset = offset_input(self.config, ee_pose)
        offset = None if offset is None else torch.from_numpy(offset).to(device)
        return float(torch.sigmoid(self(x[None].to(device), offset))[0])
