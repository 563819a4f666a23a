"""The one ``buds`` command: each subcommand lives in its own module of :mod:`buds.cli`.

A command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``main(args) -> int``; the module
parses arguments and calls a pure ``run(config)`` function of the library that tests call directly.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from buds.errors import BudsError

# Order is the order shown in --help.
COMMANDS = (
    "buds.cli.reproduce",
    "buds.cli.render",
    "buds.cli.bench",
    "buds.cli.check_task",
    "buds.cli.collect",
    "buds.cli.data",
    "buds.cli.train",
    "buds.cli.eval",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="buds", description="BUDS: stabilize to act, in simulation and on robots.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_name in COMMANDS:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:  # command not written yet
                continue
            raise
        command = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = build_parser().parse_args(argv)
    try:
        return int(args._main(args) or 0)
    except BudsError as exc:
        print(f"buds {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"buds {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
