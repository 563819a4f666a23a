"""Typed training configs and the ``quick`` / ``paper`` presets of every training kind.

``paper`` is the paper's appendix (ResNet-34 at 640x480, Adam lr 1e-4, weight decay 1e-4, 25 epochs for the
keypoint/grasp/restab models; BC-RNN with batch 100, history 20, hidden 1000, lr 1e-4, weight decay 0).
``quick`` trains on a 2-core CPU in minutes; docs/learning.md lists exactly how it deviates.

The kinds ``acting``, ``bc-stabilizer`` and ``monolithic`` are roles (:data:`POLICY_KINDS`); which algorithm
fills the role is the config's ``policy`` field, a name in :mod:`buds.training.registry` (``bc_rnn``, the
paper's BC-RNN, by default). Each registered policy brings its own config class and presets.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import ClassVar

from buds import keys
from buds.errors import ConfigError, UnknownNameError

KINDS = ("keypoint", "grasp", "restab", "acting", "bc-stabilizer", "monolithic")
POLICY_KINDS = ("acting", "bc-stabilizer", "monolithic")  # roles a registered policy algorithm fills
DEFAULT_POLICY = "bc_rnn"
PRESETS = ("quick", "paper")
COLOUR_AUGMENTS = (
    "paper",
    "strong",
    "strong_negative",
)  # ImageTrainConfig.colour_augment: buds.training.augment.colour_config
DEVICES = ("cpu", "cuda")
LR_SCHEDULES = ("constant", "cosine")


def check_range(cls: str, name: str, value, lo, hi=None) -> None:
    if value is None or value < lo or (hi is not None and value > hi):
        allowed = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{cls}.{name}={value!r}; allowed: {allowed}")


@dataclass(frozen=True)
class TrainConfig:
    """Fields every training kind shares. ``data`` is the dataset file, ``out`` the run folder."""

    kind: str = "keypoint"
    data: str = ""
    out: str = ""
    preset: str = "quick"
    seed: int = 0
    epochs: int = 10
    batch_size: int = 16
    lr: float = 1e-4
    weight_decay: float = 1e-4
    warmup_steps: int = 0
    lr_schedule: str = "constant"  # or "cosine": decay to 0 over the run
    grad_clip: float = 0.0  # 0 = no clipping
    device: str = "cpu"
    resume: bool = False
    valid_fraction: float = 0.1
    pretrained: str = ""  # optional torchvision ResNet weights (.pth / .safetensors) for the backbones
    progress: bool = True
    keep_best: str = ""  # a validation metric to minimize: the run keeps its best epoch, not its last ("": last)
    valid_every: int = 1  # validate every N epochs and after the last; keep_best chooses among validated epochs

    def __post_init__(self):
        name = type(self).__name__
        if self.kind not in KINDS:
            raise UnknownNameError("training kind", self.kind, KINDS)
        if self.preset not in PRESETS + ("custom",):
            raise UnknownNameError("preset", self.preset, PRESETS)
        if self.device.split(":")[0] not in DEVICES:
            raise ConfigError(f"{name}.device={self.device!r}; allowed: cpu, cuda, cuda:N")
        if not self.data:
            raise ConfigError(f"{name}.data is empty; give the dataset file (--data FILE)")
        if not self.out:
            raise ConfigError(f"{name}.out is empty; give the run folder (--out DIR)")
        check_range(name, "epochs", self.epochs, 1)
        check_range(name, "batch_size", self.batch_size, 1)
        check_range(name, "lr", self.lr, 1e-12, 1.0)
        check_range(name, "weight_decay", self.weight_decay, 0.0, 1.0)
        check_range(name, "warmup_steps", self.warmup_steps, 0)
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"{name}.lr_schedule={self.lr_schedule!r}; allowed: {', '.join(LR_SCHEDULES)}")
        check_range(name, "grad_clip", self.grad_clip, 0.0)
        check_range(name, "valid_fraction", self.valid_fraction, 0.0, 0.9)
        check_range(name, "valid_every", self.valid_every, 1)

    def to_json(self) -> dict:
        return {"class": type(self).__name__, **dataclasses.asdict(self)}


@dataclass(frozen=True)
class ImageTrainConfig(TrainConfig):
    """Shared by the image models (keypoint, grasp, restab). ``image_size`` is the model input (W, H)."""

    depth: int = 18
    image_size: tuple[int, int] = (128, 96)
    augment_factor: int = 10  # each epoch sees every image this many times, freshly augmented
    colour_augment: str = "paper"  # "strong": the paper's table plus hue, channel shuffle, grey, random convolutions;
    # "strong_negative": and the negative of a fifth of the images
    width: float = 1.0  # ResNet (and heatmap decoder) width multiplier; 1: the paper's networks

    def __post_init__(self):
        super().__post_init__()
        name = type(self).__name__
        if self.colour_augment not in COLOUR_AUGMENTS:
            raise UnknownNameError("colour_augment", self.colour_augment, COLOUR_AUGMENTS)
        if self.depth not in (18, 34):
            raise ConfigError(f"{name}.depth={self.depth}; allowed: 18 or 34")
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"{name}.image_size={self.image_size}; need (W, H) with both >= 32")
        check_range(name, "augment_factor", self.augment_factor, 0)
        check_range(name, "width", self.width, 0.05, 1.0)


@dataclass(frozen=True)
class KeypointTrainConfig(ImageTrainConfig):
    """Keypoint heatmap model f^k (kind ``keypoint``) or grasp model f^g (kind ``grasp``).

    ``refine_crop`` > 0 adds a fine model (:class:`~buds.models.heatmap.RefinedPointNet`) where the stored images
    are at least twice as wide as ``image_size`` (:func:`buds.training.keypoint.refines`): a second heatmap
    network on ``refine_crop``×``refine_crop`` crops of the stored full-resolution images, centred on the true
    point moved by up to ``refine_jitter_px`` stored pixels (the coarse model's error), with target sigma
    ``refine_sigma`` px. It trains first, into ``out/refine/``, for ``refine_epochs`` (0: ``epochs``).
    """

    refine_crop: int = 0
    refine_jitter_px: float = 8.0
    refine_sigma: float = 2.0
    refine_epochs: int = 0
    # The heatmap decoder's channels, deepest first (scaled by ``width``); the paper specifies only the backbone
    decoder_channels: tuple[int, int, int, int] = (256, 128, 64, 32)

    def __post_init__(self):
        super().__post_init__()
        from buds.models.heatmap import check_decoder_channels

        name = type(self).__name__
        object.__setattr__(self, "decoder_channels", check_decoder_channels(name, self.decoder_channels))
        if self.refine_crop and self.refine_crop < 32:
            raise ConfigError(f"{name}.refine_crop={self.refine_crop}; 0 (no fine model) or >= 32 px")
        check_range(name, "refine_jitter_px", self.refine_jitter_px, 0.0)
        check_range(name, "refine_sigma", self.refine_sigma, 0.1)
        check_range(name, "refine_epochs", self.refine_epochs, 0)


@dataclass(frozen=True)
class RestabTrainConfig(ImageTrainConfig):
    """Restabilizing classifier f^r. ``cameras`` empty = every camera in the file. ``consecutive``: the run-time
    rule the stored threshold is chosen for (f^r fires after this many positive steps in a row, as
    ``LoopConfig.restab_consecutive``)."""

    kind: str = "restab"
    augment_factor: int = 2
    cameras: tuple[str, ...] = ()
    consecutive: int = 3
    # Inputs cut around the stabilizer's TCP in a static camera's image: ((camera, width, height), ...), the window
    # as fractions of the image (buds.models.image.PointCrop; TaskSpec.restab_point_crops).
    point_crops: tuple = ()
    # Also read the arms' TCP offset (buds.keys.tcp_offset: the actor relative to the stabilizer), through a small
    # MLP beside the image features (TaskSpec.restab_tcp_offset).
    tcp_offset: bool = False

    def __post_init__(self):
        super().__post_init__()
        from buds.models.image import check_point_crops

        check_range(type(self).__name__, "consecutive", self.consecutive, 1)
        object.__setattr__(self, "point_crops", check_point_crops(self.point_crops, "RestabTrainConfig.point_crops"))
        if not isinstance(self.tcp_offset, bool):
            raise ConfigError(f"RestabTrainConfig.tcp_offset={self.tcp_offset!r}; allowed: true or false")


@dataclass(frozen=True)
class PolicyTrainConfig(TrainConfig):
    """Fields every acting-policy algorithm shares, for the roles ``acting``, ``bc-stabilizer``, ``monolithic``.

    ``policy`` names the registered algorithm; a subclass trains exactly the policy ``policy_name``.
    ``cameras`` / ``proprio_keys`` empty = every ``<camera>_rgb`` key / every other (T, D) float obs key.
    One epoch is ``steps_per_epoch`` gradient steps (robomimic's convention), or one pass if 0.
    """

    policy_name: ClassVar[str] = ""

    kind: str = "acting"
    policy: str = ""
    weight_decay: float = 0.0
    image_size: tuple[int, int] = (128, 96)
    cameras: tuple[str, ...] = ()
    proprio_keys: tuple[str, ...] = ()
    steps_per_epoch: int = 100
    encoder_width: float = 1.0  # ResNet-18 width multiplier of the camera encoders (quick: thinner)
    encoder_stages: int = 4  # ResNet-18 stages the camera encoders keep (4: the whole trunk)
    image_shift_px: int = 0  # random shift of each training window's images by up to this many pixels (0: none)
    # Extra image inputs cut from a camera's stored image (buds.models.image.Crop): (name, camera, u0, v0, u1, v1).
    crops: tuple = ()
    # Proprio keys the network also sees at a fine scale, as tanh(value / scale) with scale in the key's units:
    # ((key, scale), ...). A z-scored offset spans the whole approach, so the millimetres of a line-up are a
    # small fraction of one standard deviation; the tanh puts them at order one (docs/learning.md, ninth pass).
    fine_proprio: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        name = type(self).__name__
        try:
            fine = tuple((str(k), float(s)) for k, s in self.fine_proprio)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}.fine_proprio={self.fine_proprio!r}; give ((key, scale), ...)") from None
        object.__setattr__(self, "fine_proprio", fine)
        for key, scale in fine:
            if not scale > 0:
                raise ConfigError(f"{name}.fine_proprio: scale of {key!r} is {scale}; it must be > 0")
        if self.kind not in POLICY_KINDS:
            raise ConfigError(f"{name}.kind={self.kind!r}; allowed: {', '.join(POLICY_KINDS)}")
        if self.policy != self.policy_name:
            raise ConfigError(
                f"{name}.policy={self.policy!r}; a {name} trains policy {self.policy_name!r} only "
                "(preset_config(kind, preset, policy=NAME) picks the config class of NAME)"
            )
        if len(self.image_size) != 2 or min(self.image_size) < 32:
            raise ConfigError(f"{name}.image_size={self.image_size}; need (W, H) with both >= 32")
        check_range(name, "steps_per_epoch", self.steps_per_epoch, 0)
        check_range(name, "encoder_width", self.encoder_width, 0.05, 1.0)
        check_range(name, "encoder_stages", self.encoder_stages, 1, 4)
        check_range(name, "image_shift_px", self.image_shift_px, 0, min(self.image_size) // 4)
        from buds.models.image import check_crops

        object.__setattr__(self, "crops", check_crops(self.crops, f"{name}.crops"))


@dataclass(frozen=True)
class BCTrainConfig(PolicyTrainConfig):
    """BC-RNN (policy ``bc_rnn``, the paper's) for ``acting``, ``bc-stabilizer`` and ``monolithic``."""

    policy_name: ClassVar[str] = DEFAULT_POLICY

    policy: str = DEFAULT_POLICY
    seq_len: int = 20
    rnn_hidden: int = 1000
    rnn_layers: int = 2
    head: str = "gmm"
    num_modes: int = 5

    def __post_init__(self):
        super().__post_init__()
        name = type(self).__name__
        if self.head not in ("deterministic", "gmm"):
            raise ConfigError(f"{name}.head={self.head!r}; allowed: deterministic, gmm")
        for f in ("seq_len", "rnn_hidden", "rnn_layers", "num_modes"):
            check_range(name, f, getattr(self, f), 1)


CONFIG_CLASSES = {
    "keypoint": KeypointTrainConfig,
    "grasp": KeypointTrainConfig,
    "restab": RestabTrainConfig,
    "acting": BCTrainConfig,
    "bc-stabilizer": BCTrainConfig,
    "monolithic": BCTrainConfig,
}

_IMAGE_PAPER = dict(depth=34, image_size=(640, 480), lr=1e-4, weight_decay=1e-4, epochs=25, batch_size=8)
_IMAGE_QUICK = dict(depth=18, image_size=(128, 96), lr=1e-3, weight_decay=1e-4, epochs=8, batch_size=16)
# What every acting-policy algorithm shares under each preset (data, optimiser, budget, inputs).
POLICY_PRESETS: dict[str, dict] = {
    "paper": dict(
        image_size=(128, 96),
        batch_size=100,
        lr=1e-4,
        weight_decay=0.0,
        epochs=1500,
        steps_per_epoch=100,
        proprio_keys=(keys.EE_POSE,),  # the paper's p_t: both arms' TCP pose, 14-D
    ),
    "quick": dict(
        image_size=(64, 48),
        batch_size=16,
        lr=1e-3,
        weight_decay=0.0,
        epochs=30,
        steps_per_epoch=20,
        grad_clip=1.0,
        encoder_width=0.25,
        # Two of ResNet-18's four stages: a 64x48 image ends on an 8x6 map, not 2x2. Marker Cap's π^a trained in
        # 0.62 of the CPU time (418 s against 674 s); BUDS 73.3 +- 34 against 40.0 +- 33, 20 trials, one training
        # seed each (docs/learning.md, thirteenth pass).
        encoder_stages=2,
        # Marker Cap, π^a with oracle f^r, 10 trials: 13.3 % without, 36.7 % with the shift and the demos' off-axis
        # approach (docs/learning.md); the 64x48 images were memorised (train loss 1e-4, validation 0.05) without it.
        image_shift_px=4,
        proprio_keys=(keys.EE_POSE, keys.TCP_OFFSET),  # p_t plus where the actor is relative to the stabilizer
        # Validation passes every window of the validation demos (each frame seq_len times). Every 5th epoch:
        # Marker Cap's π^a (20 demos) trained in 0.79-0.81 of the time, with the same weights. Nothing selects on it.
        valid_every=5,
    ),
}
_BC_PAPER = {**POLICY_PRESETS["paper"], "seq_len": 20, "rnn_hidden": 1000, "rnn_layers": 2}
_BC_QUICK = {**POLICY_PRESETS["quick"], "seq_len": 10, "rnn_hidden": 256, "rnn_layers": 2}

# quick's point models (f^k, f^g): coarse to fine; a decoder of half the paper-scale channels (0.67 of the
# step time at 128x96) and the best validated epoch, not the last (at a constant rate one epoch can lose the point:
# docs/learning.md, twentieth pass).
_POINT_QUICK = {
    "augment_factor": 10,
    "refine_crop": 64,
    "decoder_channels": (128, 64, 32, 16),
    "keep_best": "valid_loss",
}

PRESET_VALUES: dict[tuple[str, str], dict] = {
    ("keypoint", "paper"): {**_IMAGE_PAPER, "augment_factor": 10},
    # quick: coarse to fine where the keypoint camera renders larger than the policy images (Marker Cap); strong
    # colour augmentation and 16 epochs for unseen objects (Marker Cap hard, oracle π^a: 3.3 -> 36.7 %; with the
    # paper's augmentation 16 epochs alone lost the point on 20 of 30 hard images; docs/learning.md). A constant
    # rate: with a cosine decay Marker Cap's strong-colour f^k underfit (held-out in region 1.00 / 1.00 / 0.70 ->
    # 0.60 / 0.30 / 0.37 on seen / easy / hard); Pepper Grinder's decays (TaskSpec.keypoint_lr_schedule).
    ("keypoint", "quick"): {
        **_IMAGE_QUICK,
        **_POINT_QUICK,
        "colour_augment": "strong",
        "epochs": 16,
    },
    ("grasp", "paper"): {**_IMAGE_PAPER, "augment_factor": 10},
    # quick: not f^k's strong colour: it put more held-out grasp points in region (Marker Cap seen / easy / hard 0.57 /
    # 0.33 / 0.50 -> 0.80 / 0.77 / 0.73) but gained nothing in closed loop (hard, oracle π^a: 36.7 -> 30.0 %, 20
    # trials) at twice the training time (docs/learning.md).
    # The paper-scale decoder, not _POINT_QUICK's half one: with the half decoder Marker Cap's easy markers fell
    # from 0.82 of held-out grasp points in region to 0.50 / 0.64 (closed loop 5.0 -> 0.0 %, 14 G failures); the
    # full one with the prior bias put 1.00 in region (docs/learning.md, twenty-first pass).
    ("grasp", "quick"): {**_IMAGE_QUICK, **_POINT_QUICK, "decoder_channels": (256, 128, 64, 32)},
    ("restab", "paper"): {**_IMAGE_PAPER, "batch_size": 32, "augment_factor": 2},
    ("restab", "quick"): {
        **_IMAGE_QUICK,
        # 128x96, not 64x48: at 64x48 f^r could not tell the stabilizer on the capped marker from it on the next
        # one, and fired again after every restabilize (Marker Cap, docs/learning.md).
        "image_size": (128, 96),
        # 0.25 trained in 0.55 of the time and did as well on Marker Cap, but on Cut Vegetable, where f^r fails,
        # BUDS fell from 50.0 to 28.3 (14 fʳ failures against 6; 20 trials, docs/learning.md, fourteenth pass).
        "width": 0.5,
        "epochs": 6,
        "batch_size": 32,
        "augment_factor": 2,
        "lr_schedule": "cosine",
        # Pepper Grinder's f^r overfit: validation loss 0.20 at epoch 3, 0.65 at epoch 6 (recall 0.97 -> 0.50).
        "keep_best": "valid_loss",
    },
    ("acting", "paper"): {**_BC_PAPER, "head": "gmm", "num_modes": 5},
    # quick: a deterministic head (at 600 steps the GMM's most likely mode missed the rare lift/descend phases)
    # and 1500 steps (Marker Cap with oracle stabilizing: 0.22 progress after 600 steps, 0.56 after 1500).
    ("acting", "quick"): {**_BC_QUICK, "head": "deterministic", "num_modes": 5, "epochs": 75},
    ("bc-stabilizer", "paper"): {**_BC_PAPER, "head": "gmm", "num_modes": 2},
    ("bc-stabilizer", "quick"): {**_BC_QUICK, "head": "gmm", "num_modes": 2},
    ("monolithic", "paper"): {**_BC_PAPER, "head": "gmm", "num_modes": 5},
    ("monolithic", "quick"): {**_BC_QUICK, "head": "gmm", "num_modes": 5},
}


def task_overrides(kind: str, task: str, preset: str = "quick", policy: str = DEFAULT_POLICY) -> dict:
    """What the task ``task`` changes in a ``kind`` model's ``preset`` (``TaskSpec.keypoint_colour_augment`` and
    ``keypoint_lr_schedule``, ``grasp_colour_augment``, ``restab_point_crops`` and ``restab_tcp_offset``, and for
    a ``quick`` BC-RNN π^a
    ``TaskSpec.acting_crops``); an unregistered task name changes nothing."""
    from buds.sim.task import make_task, task_names

    if task not in task_names():
        return {}
    spec = make_task(task)
    if kind == "keypoint":
        fields = {"colour_augment": spec.keypoint_colour_augment, "lr_schedule": spec.keypoint_lr_schedule}
        return {k: v for k, v in fields.items() if v}
    if kind == "grasp":
        return {"colour_augment": spec.grasp_colour_augment} if spec.grasp_colour_augment else {}
    if kind == "restab" and preset == "quick":
        fields = {"point_crops": tuple(spec.restab_point_crops), "tcp_offset": spec.restab_tcp_offset}
        return {k: v for k, v in fields.items() if v}
    if kind == "acting" and preset == "quick" and policy == DEFAULT_POLICY and spec.acting_crops:
        return {"crops": tuple(spec.acting_crops)}
    return {}


def preset_config(kind: str, preset: str, **overrides) -> TrainConfig:
    """The typed config of ``kind`` under ``preset``, with ``overrides`` (e.g. ``data``, ``out``, ``epochs``).

    For the role kinds (:data:`POLICY_KINDS`) ``overrides["policy"]`` (default ``bc_rnn``) picks the registered
    algorithm, whose config class and presets are used.

    Raises:
        UnknownNameError: unknown kind, preset or policy (the message lists the valid ones).
        ConfigError: an override that is not a field of the config class, or out of range.
    """
    if kind not in KINDS:
        raise UnknownNameError("training kind", kind, KINDS)
    if preset not in PRESETS:
        raise UnknownNameError("preset", preset, PRESETS)
    if kind in POLICY_KINDS:
        from buds.training.registry import get_policy

        spec = get_policy(overrides.get("policy", DEFAULT_POLICY))
        cls, values = spec.train_config, spec.presets[(kind, preset)]
        overrides = {**overrides, "policy": spec.name}
    elif "policy" in overrides:
        raise ConfigError(f"policy={overrides['policy']!r} applies only to the kinds {', '.join(POLICY_KINDS)}")
    else:
        cls, values = CONFIG_CLASSES[kind], PRESET_VALUES[(kind, preset)]
    unknown = set(overrides) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ConfigError(f"{cls.__name__} has no fields {sorted(unknown)}")
    return cls(**{"kind": kind, "preset": preset, **values, **overrides})


def config_from_json(d: dict) -> TrainConfig:
    """Rebuild a config from :meth:`TrainConfig.to_json` output (lists become tuples).

    Raises:
        UnknownNameError: a policy config whose ``policy`` is not registered (lists the registered ones).
        ConfigError: an unknown config class or a field out of range.
    """
    from buds.training.registry import get_policy, policy_specs

    d = dict(d)
    cls_name = d.pop("class", None)
    classes = {c.__name__: c for c in CONFIG_CLASSES.values()}
    classes.update({spec.train_config.__name__: spec.train_config for spec in policy_specs()})
    if cls_name not in classes:
        if isinstance(d.get("policy"), str):
            get_policy(d["policy"])  # an unregistered policy: the error lists the registered ones
        raise ConfigError(f"config class {cls_name!r} unknown; expected one of {sorted(classes)}")
    cls = classes[cls_name]
    names = {f.name for f in dataclasses.fields(cls)}
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k in names})


def dumps(config) -> str:
    return json.dumps(config.to_json(), indent=2)


__all__ = [
    "BCTrainConfig",
    "DEFAULT_POLICY",
    "KINDS",
    "POLICY_KINDS",
    "POLICY_PRESETS",
    "PolicyTrainConfig",
    "KeypointTrainConfig",
    "PRESETS",
    "RestabTrainConfig",
    "TrainConfig",
    "config_from_json",
    "preset_config",
]
