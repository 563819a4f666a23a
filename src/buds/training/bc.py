"""Train BC-RNN (policy ``bc_rnn``, the paper's) for ``acting``, ``bc-stabilizer`` and ``monolithic``.

All three roles read an episode file (robomimic layout) and differ only in their data and preset (head, modes).
Validation is on ``mask/valid`` of the file and reports the action MSE in raw action units.
"""

from __future__ import annotations

import torch

from buds.errors import ConfigError
from buds.models.bc_rnn import BCRNN, BCRNNConfig
from buds.policy.bc_rnn import BCRNNPolicy
from buds.training.augment import random_shift
from buds.training.config import POLICY_KINDS, PRESET_VALUES, BCTrainConfig
from buds.training.datasets import Repeat, SequenceWindows
from buds.training.loop import TrainResult, fit, seeded_init
from buds.training.policy_data import infer_keys, read_policy_data
from buds.training.registry import PolicySpec, register_policy


def run(config: BCTrainConfig) -> TrainResult:
    """Train on the episode file ``config.data``; write the run folder ``config.out``; return the result."""
    data = read_policy_data(config)
    missing = sorted({crop[1] for crop in config.crops} - set(data.cameras))
    if missing:
        raise ConfigError(f"{config.data}: crops cut from cameras {missing}, which this policy does not read")
    cameras = data.cameras + tuple(crop[0] for crop in config.crops)  # the image inputs, one encoder each
    proprio_keys = data.proprio_keys
    arch = BCRNNConfig(
        cameras=cameras,
        crops=config.crops,
        proprio_keys=proprio_keys,
        proprio_dim=data.proprio_dim,
        action_dim=data.action_dim,
        image_size=tuple(config.image_size),
        rnn_hidden=config.rnn_hidden,
        rnn_layers=config.rnn_layers,
        seq_len=config.seq_len,
        head=config.head,
        num_modes=config.num_modes,
        encoder_width=config.encoder_width,
        encoder_stages=config.encoder_stages,
        fine_inputs=data.fine_inputs(config.fine_proprio),
    )
    model = seeded_init(config.seed, lambda: BCRNN(arch))
    if config.pretrained:
        for encoder in model.encoders.values():
            encoder.backbone.load_pretrained(config.pretrained)
    data.fit_normalization(model)

    base = SequenceWindows(data.train, cameras, proprio_keys, config.seq_len, arch.image_size, config.crops)
    length = config.steps_per_epoch * config.batch_size if config.steps_per_epoch else len(base)
    train_set = Repeat(base, length)
    valid_set = SequenceWindows(data.valid, cameras, proprio_keys, config.seq_len, arch.image_size, config.crops)

    def prepare(batch: dict, device: torch.device, g: torch.Generator | None) -> dict:
        return {
            "images": {
                c: random_shift(v.to(device).float(), config.image_shift_px, g) for c, v in batch["images"].items()
            },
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
            out, _ = m(b["images"], b["proprio"])  # one forward pass for the actions and the loss
            mask = b["mask"].float()
            sq_err += (((m.actions_of(out) - b["actions"]) ** 2).mean(-1) * mask).sum().item()
            count += mask.sum().item()
            loss_sum += m.loss_of(out, b["actions"], b["mask"]).item() * len(mask)
        return {"valid_loss": loss_sum / len(valid_set), "action_mse": sq_err / max(count, 1)}

    return fit(model, train_set, objective, evaluate, config, prepare)


BC_RNN = register_policy(
    PolicySpec(
        name="bc_rnn",
        model_class=BCRNN,
        model_config=BCRNNConfig,
        train_config=BCTrainConfig,
        presets={key: values for key, values in PRESET_VALUES.items() if key[0] in POLICY_KINDS},
        train=run,
        wrapper=BCRNNPolicy,
        description="the paper's BC-RNN: ResNet-18 encoders, LSTM, deterministic or GMM head",
    )
)

__all__ = ["BC_RNN", "infer_keys", "run"]
