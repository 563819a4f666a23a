"""The registry of acting-policy algorithms (robomimic's algorithm factory, LeRobot's policy factory).

A training kind is a role (``acting``, ``bc-stabilizer``, ``monolithic``); the config's ``policy`` field names the
algorithm that fills it. Each algorithm registers one :class:`PolicySpec`: its network class and architecture
config (``buds.models``), its typed training config and presets, its train function (``buds.training``) and its
run-time wrapper (``buds.policy``). Training (:func:`buds.training.run`), configs (``preset_config``,
``config_from_json``), loading (``load_model``) and evaluation (``buds.policy.learned.load_bc_policy``) all look
the algorithm up here, so adding one is a model file, a training file and one :func:`register_policy` call::

    register_policy(PolicySpec(name="chunk", model_class=ChunkNet, model_config=ChunkConfig,
                               train_config=ChunkTrainConfig, presets=CHUNK_PRESETS, train=run,
                               wrapper=ChunkPolicy))

The built-in algorithms (``bc_rnn``, ``chunk``) register when their training module is imported; every look-up
imports them first, so they are always there.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from torch import nn

from buds.errors import ConfigError, UnknownNameError
from buds.policy.base import PolicyWrapper
from buds.training.config import POLICY_KINDS, PRESETS, PolicyTrainConfig

if TYPE_CHECKING:
    from buds.training.loop import TrainResult

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_REGISTRY: dict[str, PolicySpec] = {}


@dataclass(frozen=True)
class PolicySpec:
    """Everything that makes one acting-policy algorithm.

    Attributes:
        name: the registry name, the value of ``PolicyTrainConfig.policy`` (lower-case, ``[a-z0-9_]``).
        model_class: the network (an ``nn.Module`` built as ``model_class(model_config)``, with ``.config``
            holding ``cameras`` and ``action_dim``); checkpoints record its class name.
        model_config: the frozen dataclass of the network's architecture (``config.json``'s ``model``).
        train_config: the :class:`~buds.training.config.PolicyTrainConfig` subclass whose ``policy_name`` is ``name``.
        presets: field values per ``(kind, preset)`` for every role kind and preset.
        train: ``train(config) -> TrainResult``; writes the run folder ``config.out``.
        wrapper: the run-time :class:`~buds.policy.base.PolicyWrapper` subclass that holds the run-time
            state; loaders build it with ``wrapper.from_trained(net, train_config, dims)``.
        description: one line for listings.
    """

    name: str
    model_class: type[nn.Module]
    model_config: type
    train_config: type[PolicyTrainConfig]
    presets: Mapping[tuple[str, str], dict]
    train: Callable[[PolicyTrainConfig], TrainResult]
    wrapper: type[PolicyWrapper]
    description: str = ""

    def __post_init__(self):
        where = f"PolicySpec({self.name!r})"
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ConfigError(f"PolicySpec.name={self.name!r}; allowed: lower-case letters, digits and '_'")
        if not (isinstance(self.model_class, type) and issubclass(self.model_class, nn.Module)):
            raise ConfigError(f"{where}.model_class={self.model_class!r}; need an nn.Module subclass")
        if not dataclasses.is_dataclass(self.model_config):
            raise ConfigError(f"{where}.model_config={self.model_config!r}; need a dataclass")
        if not (isinstance(self.train_config, type) and issubclass(self.train_config, PolicyTrainConfig)):
            raise ConfigError(f"{where}.train_config={self.train_config!r}; need a PolicyTrainConfig subclass")
        if self.train_config.policy_name != self.name:
            raise ConfigError(
                f"{where}.train_config={self.train_config.__name__} has policy_name "
                f"{self.train_config.policy_name!r}; it must be {self.name!r}"
            )
        missing = [(k, p) for k in POLICY_KINDS for p in PRESETS if (k, p) not in self.presets]
        if missing:
            raise ConfigError(f"{where}.presets lacks {missing}; give values for every (kind, preset)")
        fields = {f.name for f in dataclasses.fields(self.train_config)}
        for key, values in self.presets.items():
            unknown = sorted(set(values) - fields)
            if unknown:
                raise ConfigError(f"{where}.presets[{key}] sets {unknown}, not fields of {self.train_config.__name__}")
        if not callable(self.train):
            raise ConfigError(f"{where}.train={self.train!r}; need a function train(config) -> TrainResult")
        if not (isinstance(self.wrapper, type) and issubclass(self.wrapper, PolicyWrapper)):
            raise ConfigError(f"{where}.wrapper={self.wrapper!r}; need a buds.policy.base.PolicyWrapper subclass")


def register_policy(spec: PolicySpec) -> PolicySpec:
    """Add ``spec`` to the registry; returns it.

    Raises:
        ConfigError: the name, the network class or the config class is already registered by another spec.
    """
    _load_builtins()
    for other in _REGISTRY.values():
        clash = [
            what
            for what, a, b in (
                ("name", other.name, spec.name),
                ("model_class name", other.model_class.__name__, spec.model_class.__name__),
                ("train_config name", other.train_config.__name__, spec.train_config.__name__),
            )
            if a == b
        ]
        if clash and other != spec:
            raise ConfigError(f"policy {spec.name!r}: {', '.join(clash)} already registered by policy {other.name!r}")
    _REGISTRY[spec.name] = spec
    return spec


def unregister_policy(name: str) -> None:
    """Remove a registered policy (for tests that register a toy one). Built-ins cannot be removed."""
    if name in _BUILTINS:
        raise ConfigError(f"policy {name!r} is built in; it cannot be unregistered")
    _REGISTRY.pop(name, None)


def get_policy(name: str) -> PolicySpec:
    """The registered algorithm ``name``.

    Raises:
        UnknownNameError: no such policy; the message lists the registered ones.
    """
    _load_builtins()
    if name not in _REGISTRY:
        raise UnknownNameError("policy name", name, _REGISTRY)
    return _REGISTRY[name]


def policy_names() -> tuple[str, ...]:
    """Every registered policy name, built-ins first."""
    _load_builtins()
    return tuple(_REGISTRY)


def policy_specs() -> tuple[PolicySpec, ...]:
    """Every registered :class:`PolicySpec`."""
    _load_builtins()
    return tuple(_REGISTRY.values())


_BUILTINS = ("bc_rnn", "chunk")
_loading = False


def _load_builtins() -> None:
    """Import the training modules of the built-in policies; each registers its spec on import."""
    global _loading
    if _loading or all(name in _REGISTRY for name in _BUILTINS):
        return
    _loading = True
    try:
        from buds.training import bc, chunk  # noqa: F401
    finally:
        _loading = False


__all__ = ["PolicySpec", "get_policy", "policy_names", "policy_specs", "register_policy", "unregister_policy"]
