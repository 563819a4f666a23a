"""``buds data validate FILE`` and ``buds data view FILE --out DIR``."""

from __future__ import annotations

import argparse
import sys

from buds.cli.options import count, folder, nonnegative

NAME = "data"
HELP = "check or look at a dataset file"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="data_command", metavar="ACTION", required=True)
    validate = sub.add_parser("validate", help="check structure, shapes, dtypes, values; exit 1 on problems")
    validate.add_argument("file")
    view = sub.add_parser("view", help="write contact sheets (keypoints drawn) and an episode video")
    view.add_argument("file")
    view.add_argument("--out", required=True, type=folder, help="folder for the images and video")
    view.add_argument("--episode", type=nonnegative, default=0, help="which episode to render (episode files)")
    view.add_argument("--max-images", type=count, default=64)


def main(args: argparse.Namespace) -> int:
    if args.data_command == "validate":
        from buds.data.validate import validate

        problems = validate(args.file)
        for p in problems:
            print(p)
        if problems:
            print(f"{args.file}: {len(problems)} problem(s)", file=sys.stderr)
            return 1
        print(f"{args.file}: ok")
        return 0
    from buds.data.view import view

    for path in view(args.file, args.out, max_images=args.max_images, episode=args.episode):
        print(path)
    return 0
