"""Command line: ``python -m rescue_vslam image|video|slam ...`` (``./rescue`` calls it).

Bad input ends with one line ``error: <what is wrong>`` on stderr and exit status 2.
"""

import argparse
import os
import sys
from typing import List, Optional

from rescue_vslam.params.loader import load_config
from rescue_vslam.errors import InputError


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line and exit status 2."""

    def error(self, message: str):
        raise InputError("%s: %s (see %s --help)" % (self.prog, message, self.prog))


def _common(parser: argparse.ArgumentParser, video: bool) -> None:
    parser.add_argument("--mask", help="obstacle mask image (non-zero = obstacle), frame-sized")
    parser.add_argument("--resize-mask", action="store_true",
                        help="scale a mask of another size to the frame (nearest neighbour)")
    parser.add_argument("--out", help="output folder (default out/%s)" % ("video" if video else "image"))
    parser.add_argument("--model", help="YOLO model (.pt, OpenVINO folder, .onnx, .engine)")
    parser.add_argument("--config", help="YAML file overriding keys of config/rescue.yaml")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="rescue_vslam", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="mode", parser_class=OneLineParser)
    image = sub.add_parser("image", help="one image: sector map, navigation map, cost plots")
    image.add_argument("image")
    _common(image, video=False)
    video = sub.add_parser("video", help="a video: annotated.mp4, CSV, reference frames")
    video.add_argument("video")
    _common(video, video=True)
    video.add_argument("--max-frames", type=int, help="process at most N frames")
    video.add_argument("--progress", dest="progress", action="store_true", default=None,
                       help="always show the progress bar (default: when stderr is a terminal)")
    video.add_argument("--no-progress", dest="progress", action="store_false")
    try:
        from rescue_vslam.app.slam_cli import add_slam_parser
    except ImportError:
        add_slam_parser = None
    if add_slam_parser is not None:
        add_slam_parser(sub)
    from rescue_vslam.app.mission import add_mission_parser
    add_mission_parser(sub)
    return parser


def _load(args):
    overrides = {"model_path": args.model} if args.model else None
    return load_config(args.config, overrides)


def run(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.mode is None:
        parser.print_help()
        return 2
    if args.mode == "mission":
        from rescue_vslam.app.mission import run_mission_command
        return run_mission_command(args)
    if args.mode == "slam":
        from rescue_vslam.app.slam_cli import run_slam_command
        return run_slam_command(args)
    from rescue_vslam.app import modes
    config = _load(args)
    out = args.out or os.path.join("out", args.mode)
    if args.mode == "image":
        modes.run_image(args.image, out, config, args.mask, args.resize_mask)
    else:
        if args.max_frames is not None and args.max_frames < 1:
            raise InputError("--max-frames must be >= 1, got %d" % args.max_frames)
        modes.run_video(args.video, out, config, args.mask, args.resize_mask, args.max_frames,
                        progress=args.progress)
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    try:
        return run(argv)
    except InputError as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
