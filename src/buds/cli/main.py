"""The one ``buds`` command: each subcommand lives in its own module of :mod:`buds.cli`.

A command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and ``main(args) -> int``; the module
parses arguments and calls a pure ``run(config)`` function of the library that tests call directly. Every error
ends as one line on stderr (:mod:`buds.cli.errors`); ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from buds.cli.errors import describe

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
    "buds.cli.select",
    "buds.cli.calibrate",
    "buds.cli.teleop",
    "buds.cli.annotate",
    "buds.cli.run_real",
)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``buds collect: error: ...``), exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="buds", description="BUDS: stabilize to act, in simulation and on robots.")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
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
        command.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help="show the full traceback of an error"
        )
        command.set_defaults(_main=module.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # a usage error (already printed in one line) or --help: a status, as every command
        return exc.code if isinstance(exc.code, int) else 2
    try:
        return int(args._main(args) or 0)
    except KeyboardInterrupt:
        print(f"buds {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the one error path: reported in one line, re-raised under --debug
        if args.debug:
            raise
        message, status = describe(exc)
        print(f"buds {args.command}: error: {message}", file=sys.stderr)
        return status


if __name__ == "__main__":
    sys.exit(main())
