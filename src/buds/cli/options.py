"""Argument types that range-check every numeric option while parsing, before any work starts.

Each is an ``argparse`` ``type=`` function: a bad value ends the command with one line naming the option, the value
and the allowed range (``buds collect: error: argument --n: 0 is not a count >= 1``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from buds.errors import ConfigError


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


def count(text: str) -> int:
    """A count of items, trials, steps or epochs: an int >= 1."""
    value = _int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a count >= 1")
    return value


def nonnegative(text: str) -> int:
    """A seed, offset or index: an int >= 0 (``0`` where 0 means "the default")."""
    value = _int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be >= 0")
    return value


def cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def workers(text: str) -> int:
    """Parallel processes: 1 up to the number of cores (more only contend for the same cores)."""
    value = count(text)
    if value > cores():
        raise argparse.ArgumentTypeError(f"{value} processes on {cores()} CPU cores; use at most {cores()}")
    return value


def default_workers(wanted: int) -> int:
    """A default worker count, capped at the cores of this machine."""
    return max(1, min(wanted, cores()))


def image_side(text: str) -> int:
    """One image side in pixels, within what the renderer supports."""
    from buds.sim.env import check_image_size

    value = _int(text)
    try:
        check_image_size(value, value)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).replace("width=", "side ")) from None
    return value


def image_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` within what the renderer supports."""
    from buds.sim.env import check_image_size
    from buds.sim.snapshot import parse_size

    try:
        return check_image_size(*parse_size(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def method(text: str) -> str:
    """An evaluated method: one of :data:`buds.evaluation.methods.METHODS`, or ``buds-<N>demo``."""
    from buds.errors import UnknownNameError
    from buds.evaluation.methods import check_method

    try:
        return check_method(text)
    except UnknownNameError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def folder(text: str) -> Path:
    """An output folder: it may exist, but not as a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is an existing file, not a folder; choose another path")
    return path


def new_file(text: str) -> Path | str:
    """An output file path that is not an existing folder (``""``, the "none" default, passes through)."""
    if not text:
        return ""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder; give a file path")
    return path


RANDOM_COLOURS_CHOICES = "{none,table,all}"  # metavar of --random-colours


def random_colours(text: str) -> str:
    """``--random-colours``: ``none``, ``table`` or ``all``, as :data:`buds.taskspec.RANDOM_COLOURS` spells them
    (``none`` is ``""``)."""
    from buds.taskspec import RANDOM_COLOURS

    value = "" if text == "none" else text
    if value not in RANDOM_COLOURS:
        raise argparse.ArgumentTypeError(f"{text!r}; choose one of none, table, all")
    return value
