"""Command line: ``python -m rescue_vslam image|video|slam|mission ...`` (``./rescue`` calls it).

Bad input ends with one line ``error: <what is wrong>`` on stderr and exit status 2; so does a
full disk (the line says what was saved). SIGINT, SIGTERM and SIGHUP stop the run, which writes
what it did; the exit status is then 130, 143 or 129 (see :mod:`rescue_vslam.app.signals`).
"""

import argparse
import errno
import os
import sys
from typing import List, Optional

from rescue_vslam.params.loader import load_config
from rescue_vslam.errors import InputError
from rescue_vslam.app import signals

DISK_FULL = (errno.ENOSPC, errno.EDQUOT)
_RUN = {}   # the run's output folder, for the messages of main()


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
    add_overwrite(parser)


def add_overwrite(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the outputs of an earlier run in --out (else that is "
                             "refused)")


def output_dir(args, default: str, inputs):
    """The run's OutputDir from --out/--overwrite, checked now, before anything runs."""
    from rescue_vslam.io.outputs import OutputDir
    path = getattr(args, "out", None) or default
    out = OutputDir(path, overwrite=bool(getattr(args, "overwrite", False)),
                    inputs=[p for p in inputs if p])
    _RUN["out"] = path
    return out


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
    source = args.image if args.mode == "image" else args.video
    files = [p for p in (source, args.mask, args.config) if p and os.path.isfile(p)]
    out = output_dir(args, os.path.join("out", args.mode), files)
    if args.mode == "image":
        modes.run_image(args.image, out, config, args.mask, args.resize_mask)
        return 0
    if args.max_frames is not None and args.max_frames < 1:
        raise InputError("--max-frames must be >= 1, got %d" % args.max_frames)
    processed = modes.run_video(args.video, out, config, args.mask, args.resize_mask,
                                args.max_frames, progress=args.progress)
    return interrupted_status("%d frame(s)" % processed)


def interrupted_status(done: str) -> int:
    """0, or after a stop signal one line saying what the outputs hold, and 128 + signal."""
    signum = signals.requested()
    if signum is None:
        return 0
    print("interrupted (%s): the outputs in %s cover the %s done"
          % (signals.signal_name(signum), _RUN.get("out", "--out"), done), file=sys.stderr)
    return signals.exit_status(signum)


def _disk_full(exc: OSError) -> str:
    from rescue_vslam.io.outputs import describe_saved
    out = _RUN.get("out")
    where = " writing %s" % exc.filename if exc.filename else ""
    if out is None:
        return "%s%s" % (exc.strerror or exc, where)
    return ("%s%s; saved in %s: %s" % (exc.strerror or "disk full", where, out,
                                        describe_saved(out)))


def main(argv: Optional[List[str]] = None) -> int:
    signals.install()
    _RUN.clear()
    try:
        return run(argv)
    except InputError as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in DISK_FULL:
            raise
        print("error: %s" % _disk_full(exc), file=sys.stderr)
        return 2
    except signals.Interrupted as exc:
        out = _RUN.get("out")
        print("error: interrupted (%s)%s" % (exc, "" if out is None else
                                              "; outputs in %s are whole" % out),
              file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
