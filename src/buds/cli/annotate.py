"""``buds annotate --images DIR | --episodes FILE --out FILE``: label keypoints or restabilize frames in a browser."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "annotate"
HELP = "label stabilizing/grasp keypoints (--images) or restabilize frames (--episodes) on a local web page"


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--images", type=Path, help="folder of PNG/JPEG images (depth: <name>_depth.npy beside them)")
    src.add_argument("--episodes", type=Path, help="episode file (HDF5) of rollouts to mark")
    p.add_argument("--out", type=Path, required=True, help="keypoint set or restab set to write (resumed if present)")
    p.add_argument("--kind", default="stabilizing", help="stabilizing | grasp (images)")
    p.add_argument("--camera", default="", help="camera name (images: stored with each sample; episodes: shown)")
    p.add_argument("--task", default="real", help="task name stored with keypoint samples")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: this machine only)")
    p.add_argument("--port", type=int, default=8765)


def main(args: argparse.Namespace) -> int:
    from buds.real.annotation_server import AnnotationServer
    from buds.real.annotation_store import AnnotateConfig

    mode, source = ("images", args.images) if args.images is not None else ("episodes", args.episodes)
    config = AnnotateConfig(source, args.out, mode, args.kind, args.camera, args.task, args.host, args.port)
    server = AnnotationServer(config)
    s = server.store.state()
    print(f"annotating {len(s['items'])} {mode} ({s['done']} labelled already); open {server.url}")
    print(f"every click is kept in {server.store.progress_path}; press save to write {args.out}; Ctrl-C to quit")
    try:
        server.serve_forever()
    finally:
        server.stop()
    return 0
