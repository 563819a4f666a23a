"""The one root exception of buds and its specific subclasses.

Every error a user can cause (a bad action, an unknown name, a broken dataset, a bad config or checkpoint)
raises a subclass of :class:`BudsError` with a message that says what was wrong and how to fix it.
"""

from __future__ import annotations

from collections.abc import Iterable


class BudsError(Exception):
    """Root of every error buds raises on purpose."""


class UnknownNameError(BudsError, KeyError):
    """A task, camera, method or preset name that does not exist; the message lists the valid ones."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind, self.name, self.valid = kind, name, sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid {kind}s: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the message
        return self.args[0]

    def __reduce__(self):  # a worker process's error reaches the parent whole (the default passes only the message)
        return type(self), (self.kind, self.name, self.valid)


class InvalidActionError(BudsError, ValueError):
    """An action that is non-finite, wrongly shaped or of the wrong type; nothing was executed."""


class ConfigError(BudsError, ValueError):
    """A config field outside its allowed range; the message names the field, the value and the range."""


class DatasetError(BudsError):
    """A dataset file that is missing, truncated or malformed."""


class CheckpointError(BudsError):
    """A checkpoint folder that is missing files or does not match the model it is loaded into."""


class SafetyError(BudsError):
    """A robot command refused before it reached an actuator (non-finite, outside the workspace, too large)."""


class TrainingError(BudsError):
    """Training that cannot go on (a non-finite loss or weights); nothing is marked as finished."""


class LockError(BudsError):
    """Another process writes the same file or output folder; the message names it (pid, host, command)."""


class EvaluationError(BudsError):
    """An evaluation that could not finish (e.g. a worker process died); no partial result is written."""


class SimulationError(BudsError):
    """The physics went unstable (MuJoCo found a NaN, infinite or huge position, velocity or acceleration and reset
    the simulation to its initial state): the episode cannot go on, and its result says nothing about the method."""
