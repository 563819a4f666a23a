"""``buds train KIND --data FILE --preset quick|paper --out DIR``: train one model; parses arguments only."""

from __future__ import annotations

import argparse

from buds.cli.options import count, folder, nonnegative
from buds.training.config import COLOUR_AUGMENTS, DEFAULT_POLICY, KINDS, POLICY_KINDS, PRESETS

NAME = "train"
HELP = "train a keypoint, grasp, restab, acting, bc-stabilizer or monolithic model"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=KINDS, help="what to train")
    parser.add_argument("--data", required=True, help="dataset file (HDF5)")
    parser.add_argument("--preset", choices=PRESETS, default="quick", help="hyperparameters (default: quick)")
    parser.add_argument(
        "--policy",
        default=None,
        help="for acting, bc-stabilizer, monolithic: the registered policy algorithm, e.g. bc_rnn (default, the "
        "paper's) or chunk (action chunking); an unknown name lists the registered ones",
    )
    parser.add_argument("--out", required=True, type=folder, help="run folder for checkpoint, config and metrics")
    parser.add_argument("--seed", type=nonnegative, default=0)
    parser.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    parser.add_argument("--epochs", type=count, help="override the preset's number of epochs")
    parser.add_argument("--batch-size", type=count, help="override the preset's batch size")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (default: cpu)")
    parser.add_argument("--pretrained", default="", help="torchvision ResNet weights file for the backbone")
    parser.add_argument(
        "--colour-augment",
        choices=COLOUR_AUGMENTS,
        default=None,
        help="for keypoint, grasp, restab: paper (the appendix table) or strong (plus the whole hue circle, channel "
        "shuffles, grey and random convolutions, for unseen objects) or strong_negative (and a fifth of the images as "
        "negatives); default: the preset's",
    )
    parser.add_argument(
        "--fine-proprio",
        type=fine_proprio,
        default=None,
        metavar="KEY:SCALE,...",
        help="for the BC-RNN policies: also feed tanh(value / SCALE) of these proprio keys, e.g. tcp_offset:0.005 "
        "(millimetres of a line-up that the z-score over a whole episode hides); default: none",
    )
    parser.add_argument(
        "--point-crop",
        type=point_crops,
        default=None,
        metavar="CAMERA:W:H,...",
        help="for restab: also read a window of W x H (fractions of the image) of a static camera's image centred "
        "on the stabilizer's TCP, e.g. side:0.3:0.3; none: no window; default: the task's",
    )
    parser.add_argument(
        "--tcp-offset",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="for restab: also read the arms' TCP offset (where the actor is relative to the stabilizer) beside "
        "the images; default: the task's",
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def point_crops(text: str) -> tuple[tuple[str, float, float], ...]:
    """``--point-crop``: ``CAMERA:W:H`` triples, comma-separated, each fraction in (0, 1]; ``none``: no crop."""
    if text.strip().lower() == "none":
        return ()
    crops = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        fields = part.split(":")
        try:
            camera, w, h = fields[0], float(fields[1]), float(fields[2])
        except (IndexError, ValueError):
            camera, w, h = "", 0.0, 0.0
        if len(fields) != 3 or not camera or not (0 < w <= 1 and 0 < h <= 1):
            raise argparse.ArgumentTypeError(f"{part!r}: give CAMERA:W:H with W and H in (0, 1], e.g. side:0.3:0.3")
        crops.append((camera, w, h))
    if not crops:
        raise argparse.ArgumentTypeError("give at least one CAMERA:W:H, e.g. side:0.3:0.3, or none")
    return tuple(crops)


def fine_proprio(text: str) -> tuple[tuple[str, float], ...]:
    """``--fine-proprio``: ``KEY:SCALE`` pairs, comma-separated, each scale a positive number (metres for poses)."""
    pairs = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, scale = part.partition(":")
        try:
            value = float(scale)
        except ValueError:
            value = float("nan")
        if not sep or not key or not value > 0:
            raise argparse.ArgumentTypeError(f"{part!r}: give KEY:SCALE with a scale > 0, e.g. tcp_offset:0.005")
        pairs.append((key, value))
    if not pairs:
        raise argparse.ArgumentTypeError("give at least one KEY:SCALE, e.g. tcp_offset:0.005")
    return tuple(pairs)


def main(args: argparse.Namespace) -> int:
    from buds.errors import ConfigError
    from buds.training import preset_config, run

    overrides = dict(
        data=args.data,
        out=str(args.out),
        seed=args.seed,
        resume=args.resume,
        device=args.device,
        pretrained=args.pretrained,
        progress=not args.no_progress,
    )
    if args.epochs is not None:
        overrides["epochs"] = args.epochs
    if args.batch_size is not None:
        overrides["batch_size"] = args.batch_size
    if args.policy is not None:
        overrides["policy"] = args.policy
    if args.colour_augment is not None:
        if args.kind not in ("keypoint", "grasp", "restab"):
            raise ConfigError(f"--colour-augment is for the image models (keypoint, grasp, restab), not {args.kind}")
        overrides["colour_augment"] = args.colour_augment
    if args.fine_proprio is not None:
        if args.kind not in POLICY_KINDS:
            raise ConfigError(f"--fine-proprio is for the policies ({', '.join(POLICY_KINDS)}), not {args.kind}")
        overrides["fine_proprio"] = args.fine_proprio
    if args.point_crop is not None:
        if args.kind != "restab":
            raise ConfigError(f"--point-crop is for the restabilizing classifier (restab), not {args.kind}")
        overrides["point_crops"] = args.point_crop
    if args.tcp_offset is not None:
        if args.kind != "restab":
            raise ConfigError(f"--tcp-offset is for the restabilizing classifier (restab), not {args.kind}")
        overrides["tcp_offset"] = args.tcp_offset
    # The task's own preset changes (TaskSpec); a flag given on the command line wins over the task's value.
    if args.kind in ("keypoint", "grasp", "restab", "acting"):
        overrides = (
            _task_overrides(args.kind, args.data, args.preset, args.policy or DEFAULT_POLICY, overrides) | overrides
        )
    result = run(preset_config(args.kind, args.preset, **overrides))
    if result.metrics:
        print("final validation: " + ", ".join(f"{k}={v:.4g}" for k, v in result.metrics.items()))
    return 0


def _task_overrides(kind: str, data: str, preset: str, policy: str, given: dict) -> dict:
    """The preset changes of the task the data was recorded on (``TaskSpec.keypoint_colour_augment`` and
    ``keypoint_lr_schedule``, ``grasp_colour_augment``, ``restab_point_crops``, ``restab_tcp_offset``,
    ``acting_crops``), said aloud; those
    ``given`` on the command line are left out."""
    from pathlib import Path

    from buds.data.episodes import read_env_meta
    from buds.data.keypoints import keypoint_set_tasks
    from buds.errors import DatasetError
    from buds.training.config import task_overrides

    if not Path(data).exists():
        return {}  # the trainer reports the missing file
    try:
        tasks = keypoint_set_tasks(data) if kind in ("keypoint", "grasp") else [read_env_meta(data).get("task")]
    except DatasetError:
        return {}  # not a file of this kind: the trainer says what is wrong with it
    found = [task_overrides(kind, t, preset, policy) for t in tasks if isinstance(t, str)]
    if len(found) != 1:
        return {}
    found[0] = {k: v for k, v in found[0].items() if k not in given}
    if not found[0]:
        return {}
    print(f"buds train {kind}: {tasks[0]} sets " + ", ".join(f"{k}={v}" for k, v in found[0].items()))
    return found[0]
