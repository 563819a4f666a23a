"""The policy registry: every registered policy trains, saves, loads and acts through one path; a toy third
policy defined here becomes usable by name (config, training, CLI, checkpoint, run-time wrapper)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
import torch
from torch.utils.data import Dataset

from buds.cli.main import main
from buds.data.synthetic import write_episodes
from buds.errors import CheckpointError, ConfigError, UnknownNameError
from buds.models.normalization import PolicyNormalization
from buds.policy.base import PolicyWrapper
from buds.policy.inputs import policy_inputs
from buds.policy.learned import load_bc_policy
from buds.training import load_model, preset_config, run
from buds.training.config import POLICY_KINDS, PRESETS, PolicyTrainConfig
from buds.training.datasets import proprio_array
from buds.training.loop import TrainResult, fit, seeded_init
from buds.training.policy_data import read_policy_data
from buds.training.registry import (
    PolicySpec,
    get_policy,
    policy_names,
    register_policy,
    unregister_policy,
)

SIZE = (64, 48)
COMMON = dict(image_size=SIZE, batch_size=4, steps_per_epoch=2, epochs=1, progress=False)
TINY = {"bc_rnn": dict(rnn_hidden=32, seq_len=4), "chunk": dict(chunk_size=4, hidden=32)}
BUILTIN = ("bc_rnn", "chunk")


@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    d = tmp_path_factory.mktemp("episodes")
    return {
        3: write_episodes(d / "ep3.hdf5", episodes=4, steps=6, size=SIZE),
        14: write_episodes(d / "ep14.hdf5", episodes=4, steps=6, size=SIZE, action_dim=14),
    }


def _observations(n: int, seed: int = 0) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [
        {
            "overhead_rgb": rng.integers(0, 255, (SIZE[1], SIZE[0], 3), dtype=np.uint8),
            "wrist_rgb": rng.integers(0, 255, (SIZE[1], SIZE[0], 3), dtype=np.uint8),
            "ee_pose": rng.uniform(-1, 1, 3).astype(np.float32),
            "tcp_offset": rng.uniform(-1, 1, 3).astype(np.float32),
        }
        for _ in range(n)
    ]


def test_builtin_policies_are_registered_and_default_is_bc_rnn():
    assert policy_names()[:2] == BUILTIN
    for kind in POLICY_KINDS:
        assert preset_config(kind, "quick", data="x", out="y").policy == "bc_rnn"
        assert type(preset_config(kind, "paper", data="x", out="y", policy="chunk")).__name__ == "ChunkTrainConfig"


@pytest.mark.parametrize("name", BUILTIN)
@pytest.mark.parametrize("kind", ["acting", "monolithic"])
def test_every_policy_trains_saves_loads_resets_and_acts(name, kind, episodes, tmp_path):
    action_dim = 14 if kind == "monolithic" else 3
    spec = get_policy(name)
    config = preset_config(
        kind, "quick", data=str(episodes[action_dim]), out=str(tmp_path), policy=name, **COMMON, **TINY[name]
    )
    result = run(config)
    assert np.isfinite(result.metrics["action_mse"]) and np.isfinite(result.metrics["valid_loss"])
    meta = json.loads((tmp_path / "config.json").read_text())
    assert meta["train"]["policy"] == name and meta["model_class"] == spec.model_class.__name__

    net, loaded_config = load_model(tmp_path)
    assert type(net) is spec.model_class and loaded_config == config
    policy = load_bc_policy(tmp_path, (action_dim,))
    assert type(policy) is spec.wrapper and policy.net.config == net.config

    obs = _observations(6)
    policy.reset()
    first = np.stack([policy.act(o) for o in obs])
    assert first.shape == (6, action_dim) and first.dtype == np.float32 and np.isfinite(first).all()
    # Run-time state: without a reset the same observations give other actions (the LSTM state / the queued
    # chunks carry over); after a reset they give exactly the first ones again.
    carried = np.stack([policy.act(o) for o in obs])
    assert not np.allclose(first, carried)
    policy.reset()
    np.testing.assert_array_equal(np.stack([policy.act(o) for o in obs]), first)
    # The network itself holds no episode state: a second wrapper over the same network acts the same.
    twin = spec.wrapper.from_trained(net, loaded_config)
    twin.reset()
    np.testing.assert_array_equal(np.stack([twin.act(o) for o in obs]), first)
    # ... and so does the network just trained (in memory), i.e. save/load kept everything.
    fresh = spec.wrapper.from_trained(result.model, config)
    fresh.reset()
    np.testing.assert_array_equal(np.stack([fresh.act(o) for o in obs]), first)

    selected = load_bc_policy(tmp_path, (action_dim,), slice(0, 2))
    selected.reset()
    np.testing.assert_array_equal(selected.act(obs[0]), first[0, :2])
    with pytest.raises(CheckpointError, match=f"{action_dim}-D"):
        load_bc_policy(tmp_path, (7,))


def test_unknown_policy_names_list_the_registered_ones(episodes, tmp_path):
    with pytest.raises(UnknownNameError, match="valid policy names: bc_rnn, chunk"):
        preset_config("acting", "quick", data="x", out="y", policy="act")
    with pytest.raises(ConfigError, match="policy='chunk' applies only to the kinds acting"):
        preset_config("restab", "quick", data="x", out="y", policy="chunk")
    with pytest.raises(ConfigError, match="ChunkTrainConfig has no fields \\['rnn_hidden'\\]"):
        preset_config("acting", "quick", data="x", out="y", policy="chunk", rnn_hidden=8)
    with pytest.raises(ConfigError, match="BCTrainConfig.policy='chunk'"):
        dataclasses.replace(preset_config("acting", "quick", data="x", out="y"), policy="chunk")

    run(preset_config("acting", "quick", data=str(episodes[3]), out=str(tmp_path), policy="chunk", **COMMON))
    meta = json.loads((tmp_path / "config.json").read_text())
    meta["train"]["policy"] = "diffusion"
    (tmp_path / "config.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="policy 'diffusion', not registered.*bc_rnn.*chunk"):
        load_model(tmp_path)


def test_old_checkpoints_without_a_policy_field_load_as_bc_rnn(episodes, tmp_path):
    run(preset_config("acting", "quick", data=str(episodes[3]), out=str(tmp_path), **COMMON, **TINY["bc_rnn"]))
    meta = json.loads((tmp_path / "config.json").read_text())
    del meta["train"]["policy"]  # as written before policies were registered
    (tmp_path / "config.json").write_text(json.dumps(meta))
    net, config = load_model(tmp_path)
    assert config.policy == "bc_rnn" and type(net).__name__ == "BCRNN"
    assert type(load_bc_policy(tmp_path, (3,))).__name__ == "BCRNNPolicy"


def test_cli_trains_the_policy_it_names(episodes, tmp_path, capsys):
    base = ["train", "acting", "--data", str(episodes[3]), "--epochs", "1", "--batch-size", "4", "--no-progress"]
    assert main([*base, "--policy", "chunk", "--out", str(tmp_path / "chunk")]) == 0
    meta = json.loads((tmp_path / "chunk" / "config.json").read_text())
    assert meta["train"]["policy"] == "chunk" and meta["model_class"] == "ChunkNet"
    capsys.readouterr()
    assert main([*base, "--policy", "nope", "--out", str(tmp_path / "nope")]) == 2
    assert "valid policy names: bc_rnn, chunk" in capsys.readouterr().err
    restab = ["train", "restab", "--data", str(episodes[3]), "--policy", "chunk", "--out", str(tmp_path / "r")]
    assert main(restab) == 2
    assert "applies only to the kinds" in capsys.readouterr().err


# ----- a toy third policy, defined only here -----------------------------------------------------------
@dataclass(frozen=True)
class ToyConfig:
    cameras: tuple[str, ...] = ()
    proprio_keys: tuple[str, ...] = ()
    proprio_dim: int = 3
    action_dim: int = 3


class ToyNet(PolicyNormalization):
    """Proprio (B, P) -> normalised action (B, A): one linear layer."""

    def __init__(self, config: ToyConfig):
        super().__init__()
        self.config = config
        self.linear = torch.nn.Linear(config.proprio_dim, config.action_dim)
        self.register_normalization(config.action_dim, config.proprio_dim)

    def forward(self, proprio: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.linear(self.normalize_proprio(proprio)))


@dataclass(frozen=True)
class ToyTrainConfig(PolicyTrainConfig):
    policy_name: ClassVar[str] = "toy_linear"
    policy: str = "toy_linear"
    proprio_keys: tuple[str, ...] = ("tcp_offset",)


@dataclass(frozen=True)
class ToyTwoTrainConfig(ToyTrainConfig):
    policy_name: ClassVar[str] = "toy_two"
    policy: str = "toy_two"


class _Steps(Dataset):
    def __init__(self, proprio: torch.Tensor, actions: torch.Tensor):
        self.proprio, self.actions = proprio, actions

    def __len__(self) -> int:
        return len(self.actions)

    def __getitem__(self, i: int) -> dict:
        return {"proprio": self.proprio[i], "actions": self.actions[i]}


def train_toy(config: ToyTrainConfig) -> TrainResult:
    data = read_policy_data(config)
    net = seeded_init(config.seed, lambda: ToyNet(ToyConfig((), data.proprio_keys, data.proprio_dim, data.action_dim)))
    data.fit_normalization(net)
    proprio = torch.cat([proprio_array(ep, data.proprio_keys) for ep in data.train])
    actions = torch.cat([torch.as_tensor(ep.actions) for ep in data.train])

    def objective(m, b):
        return ((m(b["proprio"]) - m.normalize_actions(b["actions"])) ** 2).mean()

    def evaluate(m):
        return {"action_mse": float(((m.unnormalize_actions(m(proprio)) - actions) ** 2).mean())}

    return fit(net, _Steps(proprio, actions), objective, evaluate, config, lambda b, d, g: b)


class ToyPolicy(PolicyWrapper):
    """Run-time state: the number of steps since the last reset (scales the action down as it grows)."""

    def __init__(self, net: ToyNet, dims=None):
        super().__init__(net, dims)
        self.steps = 0

    def reset(self) -> None:
        self.steps = 0

    @torch.no_grad()
    def full_action(self, obs):
        c = self.net.config
        _, proprio = policy_inputs(obs, c.cameras, (64, 48), c.proprio_keys, torch.device("cpu"))
        self.steps += 1
        return (self.net.unnormalize_actions(self.net(proprio))[0] / self.steps).numpy().astype(np.float32)


def _toy_spec(**changes) -> PolicySpec:
    fields = dict(
        name="toy_linear",
        model_class=ToyNet,
        model_config=ToyConfig,
        train_config=ToyTrainConfig,
        presets={(k, p): {"lr": 1e-2, "epochs": 3} for k in POLICY_KINDS for p in PRESETS},
        train=train_toy,
        wrapper=ToyPolicy,
    )
    return PolicySpec(**{**fields, **changes})


@pytest.fixture
def toy():
    spec = register_policy(_toy_spec())
    yield spec
    unregister_policy(spec.name)


def test_a_registered_toy_policy_is_usable_by_name(toy, episodes, tmp_path):
    assert "toy_linear" in policy_names() and get_policy("toy_linear") is toy
    config = preset_config("acting", "quick", data=str(episodes[3]), out=str(tmp_path / "api"), progress=False)
    assert config.policy == "bc_rnn"  # registering a policy changes no default
    config = preset_config(
        "acting", "quick", data=str(episodes[3]), out=str(tmp_path / "api"), policy="toy_linear", progress=False
    )
    assert type(config) is ToyTrainConfig and config.epochs == 3 and config.lr == 1e-2
    result = run(config)
    assert result.metrics["action_mse"] < 0.1  # the synthetic actions are tcp_offset / 3: linear, learnable

    # the CLI, the checkpoint and the run-time wrapper all go through the same registry
    out = tmp_path / "cli"
    args = ["train", "bc-stabilizer", "--data", str(episodes[3]), "--policy", "toy_linear", "--out", str(out)]
    assert main([*args, "--no-progress"]) == 0
    net, loaded = load_model(out)
    assert type(net) is ToyNet and type(loaded) is ToyTrainConfig and loaded.kind == "bc-stabilizer"
    policy = load_bc_policy(out, (3,))
    assert type(policy) is ToyPolicy
    obs = _observations(3)
    policy.reset()
    a = [policy.act(o) for o in obs]
    assert policy.steps == 3 and all(x.shape == (3,) and np.isfinite(x).all() for x in a)
    policy.reset()
    assert policy.steps == 0
    np.testing.assert_array_equal(policy.act(obs[0]), a[0])

    unregister_policy("toy_linear")
    with pytest.raises(CheckpointError, match="'toy_linear', not registered"):
        load_model(out)
    register_policy(toy)  # for the fixture's teardown


def test_registration_is_checked(toy):
    with pytest.raises(ConfigError, match="name already registered by policy 'toy_linear'"):
        register_policy(_toy_spec(train=lambda c: None))
    with pytest.raises(ConfigError, match="already registered by policy 'bc_rnn'"):
        register_policy(
            _toy_spec(name="toy_two", train_config=ToyTwoTrainConfig, model_class=get_policy("bc_rnn").model_class)
        )
    with pytest.raises(ConfigError, match="policy_name 'toy_linear'; it must be 'toy_three'"):
        _toy_spec(name="toy_three")
    with pytest.raises(ConfigError, match="presets lacks \\[\\('monolithic', 'paper'\\)\\]"):
        _toy_spec(presets={(k, p): {} for k in POLICY_KINDS for p in PRESETS if (k, p) != ("monolithic", "paper")})
    with pytest.raises(ConfigError, match="sets \\['rnn_hidden'\\]"):
        _toy_spec(presets={(k, p): {"rnn_hidden": 8} for k in POLICY_KINDS for p in PRESETS})
    with pytest.raises(ConfigError, match="PolicyWrapper subclass"):
        _toy_spec(wrapper=object)
    with pytest.raises(ConfigError, match="lower-case"):
        _toy_spec(name="Toy Linear")
    with pytest.raises(ConfigError, match="built in"):
        unregister_policy("bc_rnn")


def test_reproduce_overrides_pick_the_policy(episodes, tmp_path):
    """``ReproduceConfig.overrides[kind]["policy"]`` reaches the training of that role (tiny preset)."""
    from buds.pipeline.reproduce import ReproduceConfig, train_stage

    config = ReproduceConfig(
        preset="tiny",
        out=tmp_path,
        only_methods=("monolithic",),
        progress=False,
        overrides={"monolithic": {"policy": "chunk", "batch_size": 4}},
    )
    folders = train_stage(config, "marker_cap", {"bimanual": episodes[14]})
    assert set(folders) == {"monolithic"}
    net, trained = load_model(folders["monolithic"])
    assert trained.policy == "chunk" and type(net).__name__ == "ChunkNet" and trained.steps_per_epoch == 2
    assert type(load_bc_policy(folders["monolithic"], (14,))).__name__ == "ChunkPolicy"
