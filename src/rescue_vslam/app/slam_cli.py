"""The ``slam`` sub-command: ``rescue slam SOURCE --calib CALIB [--out DIR] [--max-frames N]
[--fps F] [--gt poses.txt] [--config YAML] [--no-loop-closure] [--sync]``.

``cli.py`` adds it with :func:`add_slam_parser` and runs it with :func:`run_slam_command`;
bad input raises :class:`rescue_vslam.errors.InputError` (printed as one line, exit 2)."""

import argparse


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("must be an integer, got %r" % text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be >= 1, got %d" % value)
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("must be a number, got %r" % text)
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError("must be > 0, got %r" % text)
    return value


def add_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="always show the progress bar (default: when stderr is a terminal)")
    p.add_argument("--no-progress", dest="progress", action="store_false")


def add_slam_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "slam", help="monocular ORB SLAM on an image folder or a video",
        description="Monocular ORB SLAM on a folder of images (sorted by name) or a video. "
                    "Writes trajectory_tum.txt, keyframes_tum.txt, map_points.ply and "
                    "trajectory.png to --out and prints one summary line.")
    p.add_argument("source", metavar="SOURCE", help="folder of images or a video file")
    p.add_argument("--calib", required=True,
                   help="KITTI calib.txt (P0 line) or ROS camera_info YAML")
    p.add_argument("--out", default="out/slam", help="output folder (default: out/slam)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the outputs of an earlier run in --out (else that is refused)")
    p.add_argument("--max-frames", type=_positive_int, default=None, metavar="N")
    p.add_argument("--fps", type=_positive_float, default=None, metavar="F",
                   help="frame rate for timestamps (default: 10 for folders, the video's)")
    p.add_argument("--gt", default=None, metavar="POSES",
                   help="KITTI poses.txt ground truth: print ATE, draw it in the plot")
    p.add_argument("--config", default=None, metavar="YAML",
                   help="overrides of config/slam.yaml")
    p.add_argument("--camera-height", type=_positive_float, default=None, metavar="M",
                   help="camera height above the floor in metres: makes the outputs metric")
    p.add_argument("--no-loop-closure", action="store_true", help="disable loop closing")
    add_progress(p)
    p.add_argument("--sync", action="store_true",
                   help="local mapping in the tracking thread (deterministic, slower)")
    p.set_defaults(func=run_slam_command)
    return p


def run_slam_command(args: argparse.Namespace) -> int:
    from rescue_vslam.app.cli import interrupted_status, output_dir
    from rescue_vslam.app.slam_mode import run_slam, summary_line
    out = output_dir(args, "out/slam", [args.source, args.calib, args.gt, args.config])
    overrides = {}  # type: Dict[str, Any]
    if getattr(args, "no_loop_closure", False):
        overrides["loop_closure"] = False
    if getattr(args, "sync", False):
        overrides["threaded"] = False
    if getattr(args, "camera_height", None) is not None:
        overrides["camera_height_m"] = args.camera_height
    summary = run_slam(args.source, args.calib, out_dir=out, max_frames=args.max_frames,
                       fps=args.fps, gt=args.gt, config=args.config, overrides=overrides or None,
                       progress=getattr(args, "progress", False))
    print(summary_line(summary), flush=True)
    return interrupted_status("%d frame(s)" % summary["frames"])


def main(argv=None) -> int:
    """Stand-alone entry (``python -m rescue_vslam.app.slam_cli …``) for when cli.py is absent."""
    import sys
    from rescue_vslam.errors import InputError
    parser = argparse.ArgumentParser(prog="rescue")
    sub = parser.add_subparsers(dest="command", required=True)
    add_slam_parser(sub)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2


if __name__ == "__main__":
    import sys
    sys.exit(main())
