"""Train the action-chunking policy (policy ``chunk``) for ``acting``, ``bc-stabilizer`` or ``monolithic``.

Each training item is one observation and the K actions that follow it in the demonstration (ACT's target);
chunks running past an episode's end are padded with its last action and masked out of the loss. The loss is
ACT's L1 (or MSE) in normalised action units. Validation reports ``action_mse`` of the chunk's first action in
raw units (comparable with BC-RNN's), ``chunk_mse`` over the whole chunk, and ``valid_loss``.

Presets: the data, optimiser and step budget of BC-RNN in the same role and preset (so the two compare on equal
terms), with the chunk's own sizes: ``quick`` K = 10 (1 s at 10 Hz), MLP 2 x 256; ``paper`` K = 20, MLP 2 x 1024.
The paper has no chunking policy; ``paper`` here is only the paper's BC budget.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import torch

from buds.errors import ConfigError
from buds.models.chunk import ChunkConfig, ChunkNet
from buds.policy.chunk import ChunkPolicy
from buds.training.augment import random_shift
from buds.training.config import POLICY_KINDS, PRESET_VALUES, PRESETS, PolicyTrainConfig, check_range
from buds.training.datasets import Repeat, SequenceWindows
from buds.training.loop import TrainResult, fit, seeded_init
from buds.training.policy_data import read_policy_data
from buds.training.registry import PolicySpec, register_policy

LOSSES = ("l1", "mse")


@dataclass(frozen=True)
class ChunkTrainConfig(PolicyTrainConfig):
    """The action-chunking policy: ``chunk_size`` actions per observation, an MLP of ``layers`` x ``hidden``.

    ``ensemble_decay`` is the run-time temporal-ensembling decay m (weights exp(-m i), i = 0 the oldest chunk).
    """

    policy_name: ClassVar[str] = "chunk"

    policy: str = "chunk"
    chunk_size: int = 10
    hidden: int = 512
    layers: int = 2
    loss: str = "l1"
    ensemble_decay: float = 0.01

    def __post_init__(self):
        super().__post_init__()
        name = type(self).__name__
        for f in ("chunk_size", "hidden", "layers"):
            check_range(name, f, getattr(self, f), 1)
        if self.loss not in LOSSES:
            raise ConfigError(f"{name}.loss={self.loss!r}; allowed: {', '.join(LOSSES)}")
        check_range(name, "ensemble_decay", self.ensemble_decay, 0.0, 10.0)


_SHARED = {f.name for f in dataclasses.fields(PolicyTrainConfig)}
_SIZES = {
    "quick": dict(chunk_size=10, hidden=256, layers=2),
    "paper": dict(chunk_size=20, hidden=1024, layers=2),
}
CHUNK_PRESETS: dict[tuple[str, str], dict] = {
    (kind, preset): {
        **{k: v for k, v in PRESET_VALUES[(kind, preset)].items() if k in _SHARED},
        **_SIZES[preset],
    }
    for kind in POLICY_KINDS
    for preset in PRESETS
}


class ChunkWindows(SequenceWindows):
    """One item per step of every episode: the observation there and the next ``chunk_size`` actions.

    Items: ``{"images": {camera: uint8 (3, h, w)}, "proprio": (P,), "actions": (K, A), "mask": bool (K,)}``.
    """

    def __getitem__(self, i: int) -> dict:
        e, start = self.index[i]
        n = len(self.actions[e])
        steps = torch.arange(start, start + self.seq_len)
        mask = steps < n
        return {
            "images": {c: v[e][start] for c, v in self.images.items()},
            "proprio": self.proprio[e][start],
            "actions": self.actions[e][steps.clamp(max=n - 1)],
            "mask": mask,
        }


def chunk_loss(net: ChunkNet, batch: dict, kind: str = "l1") -> torch.Tensor:
    """Mean L1 (or squared) error in normalised units over the unmasked chunk steps of ``batch``."""
    error = net(batch["images"], batch["proprio"]) - net.normalize_actions(batch["actions"])
    per_step = (error.abs() if kind == "l1" else error**2).mean(-1)
    mask = batch["mask"].float()
    return (per_step * mask).sum() / mask.sum().clamp(min=1)


def run(config: ChunkTrainConfig) -> TrainResult:
    """Train on the episode file ``config.data``; write the run folder ``config.out``; return the result."""
    if config.crops:
        raise ConfigError(f"policy chunk takes no crops (crops={config.crops}); use policy bc_rnn or drop them")
    if config.fine_proprio:
        raise ConfigError(
            f"policy chunk takes no fine_proprio (fine_proprio={config.fine_proprio}); use policy bc_rnn or drop it"
        )
    data = read_policy_data(config)
    arch = ChunkConfig(
        cameras=data.cameras,
        proprio_keys=data.proprio_keys,
        proprio_dim=data.proprio_dim,
        action_dim=data.action_dim,
        image_size=tuple(config.image_size),
        encoder_width=config.encoder_width,
        encoder_stages=config.encoder_stages,
        chunk_size=config.chunk_size,
        hidden=config.hidden,
        layers=config.layers,
    )
    model = seeded_init(config.seed, lambda: ChunkNet(arch))
    if config.pretrained:
        for encoder in model.encoders.values():
            encoder.backbone.load_pretrained(config.pretrained)
    data.fit_normalization(model)

    base = ChunkWindows(data.train, data.cameras, data.proprio_keys, config.chunk_size, arch.image_size)
    length = config.steps_per_epoch * config.batch_size if config.steps_per_epoch else len(base)
    train_set = Repeat(base, length)
    valid_set = ChunkWindows(data.valid, data.cameras, data.proprio_keys, config.chunk_size, arch.image_size)

    def prepare(batch: dict, device: torch.device, g: torch.Generator | None) -> dict:
        return {
            "images": {
                c: random_shift(v.to(device).float()[:, None], config.image_shift_px, g)[:, 0]
                for c, v in batch["images"].items()
            },
            "proprio": batch["proprio"].to(device),
            "actions": batch["actions"].to(device),
            "mask": batch["mask"].to(device),
        }

    def objective(m: ChunkNet, batch: dict) -> torch.Tensor:
        return chunk_loss(m, batch, config.loss)

    def evaluate(m: ChunkNet) -> dict:
        if len(valid_set) == 0:
            return {}
        device = next(m.parameters()).device
        first_err, chunk_err, count, loss_sum = 0.0, 0.0, 0.0, 0.0
        for raw in torch.utils.data.DataLoader(valid_set, batch_size=32):
            b = prepare(raw, device, None)
            sq = ((m.predict(b["images"], b["proprio"]) - b["actions"]) ** 2).mean(-1)  # (B, K)
            mask = b["mask"].float()
            first_err += sq[:, 0].sum().item()  # the first step of a chunk is never padding
            chunk_err += (sq * mask).sum().item()
            count += mask.sum().item()
            loss_sum += chunk_loss(m, b, config.loss).item() * len(mask)
        n = len(valid_set)
        return {"valid_loss": loss_sum / n, "action_mse": first_err / n, "chunk_mse": chunk_err / max(count, 1)}

    return fit(model, train_set, objective, evaluate, config, prepare)


CHUNK = register_policy(
    PolicySpec(
        name="chunk",
        model_class=ChunkNet,
        model_config=ChunkConfig,
        train_config=ChunkTrainConfig,
        presets=CHUNK_PRESETS,
        train=run,
        wrapper=ChunkPolicy,
        description="ACT-style action chunking: K actions per observation, temporal ensembling at run time",
    )
)

__all__ = ["CHUNK", "CHUNK_PRESETS", "ChunkTrainConfig", "ChunkWindows", "chunk_loss", "run"]
