"""Train BC-RNN: the acting policy (``acting``), BC-Stabilizer (``bc-stabilizer``) and ``monolithic``.

All three read an episode file (robomimic layout) and differ only in their data and preset (head, modes).
Validation is on ``mask/valid`` of the file and reports the action MSE in raw action units.
"""

from __future__ import annotations

import numpy as np
import torch

from buds import keys
from buds.data.episodes import Episode, read_episodes, read_split
from buds.errors import DatasetError
from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.training.config import BCTrainConfig
from buds.training.datasets import Repeat, SequenceWindows, proprio_array
from buds.training.loop import TrainResult, fit, seeded_init


def infer_keys(ep: Episode) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Cameras (from ``<camera>_rgb`` keys) and proprio keys (other (T, D) float obs) of an episode."""
    cameras = tuple(k[: -len(keys.RGB) - 1] for k in sorted(ep.obs) if k.endswith("_" + keys.RGB))
    proprio = tuple(
        k
        for k in sorted(ep.obs)
        if ep.obs[k].ndim == 2 and np.issubdtype(ep.obs[k].dtype, np.floating) and not k.endswith("_" + keys.DEPTH)
    )
    return cameras, proprio


def run(config: BCTrainConfig) -> TrainResult:
    """Train on the episode file ``config.data``; write the run folder ``config.out``; return the result."""
    train_names, valid_names = read_split(config.data)
    if not train_names:
        raise DatasetError(f"{config.data}: mask/train is empty; record more episodes")
    first = read_episodes(config.data, names=train_names[:1])[0]
    cameras, proprio_keys = infer_keys(first)
    cameras, proprio_keys = tuple(config.cameras) or cameras, tuple(config.proprio_keys) or proprio_keys
    obs_keys = [keys.image_key(c) for c in cameras] + list(proprio_keys)
    train_eps = read_episodes(config.data, obs_keys, train_names)
    valid_eps = read_episodes(config.data, obs_keys, valid_names) if valid_names else []

    arch = BCRNNConfig(
        cameras=cameras,
        proprio_keys=proprio_keys,
        proprio_dim=int(proprio_array(first, proprio_keys).shape[1]),
        action_dim=int(first.actions.shape[1]),
        image_size=tuple(config.image_size),
        rnn_hidden=config.rnn_hidden,
        rnn_layers=config.rnn_layers,
        seq_len=config.seq_len,
        head=config.head,
        num_modes=config.num_modes,
        encoder_width=config.encoder_width,
    )
    model = seeded_init(config.seed, lambda: BCRNN(arch))
    if config.pretrained:
        for encoder in model.encoders.values():
            encoder.backbone.load_pretrained(config.pretrained)
    model.set_normalization(
        np.concatenate([ep.actions for ep in train_eps]).astype(np.float32),
        np.concatenate([proprio_array(ep, proprio_keys).numpy() for ep in train_eps]),
    )

    base = SequenceWindows(train_eps, cameras, proprio_keys, config.seq_len, arch.image_size)
    length = config.steps_per_epoch * config.batch_size if config.steps_per_epoch else len(base)
    train_set = Repeat(base, length)
    valid_set = SequenceWindows(valid_eps, cameras, proprio_keys, config.seq_len, arch.image_size)

    def prepare(batch: dict, device: torch.device, g: torch.Generator) -> dict:
        return {
            "images": {c: v.to(device).float() for c, v in batch["images"].items()},
            "proprio": batch["proprio"].to(device),
            "actions": batch["actions"].to(device),
            "mask": batch["mask"].to(device),
        }

    def objective(m: BCRNN, batch: dict) -> torch.Tensor:
        return m.loss(batch["images"], batch["proprio"], batch["actions"], batch["mask"])

    def evaluate(m: BCRNN) -> dict:
        if len(valid_set) == 0:
            return {}
        device = next(m.parameters()).device
        loader = torch.utils.data.DataLoader(valid_set, batch_size=32)
        sq_err, count, loss_sum = 0.0, 0, 0.0
        for raw in loader:
            b = prepare(raw, device, None)
            pred, _ = m.predict(b["images"], b["proprio"])
            mask = b["mask"].float()
            sq_err += (((pred - b["actions"]) ** 2).mean(-1) * mask).sum().item()
            count += mask.sum().item()
            loss_sum += m.loss(b["images"], b["proprio"], b["actions"], b["mask"]).item() * len(mask)
        return {"valid_loss": loss_sum / len(valid_set), "action_mse": sq_err / max(count, 1)}

    return fit(model, train_set, objective, evaluate, config, prepare)
