"""``python -m rescue_vslam.scenario --seed N --out DIR [--frames N] [--video PATH]
[--overwrite]``: write one scenario; one summary line on stdout, exit 2 on bad input."""

import argparse
import sys
from typing import List, Optional

from rescue_vslam.errors import InputError


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rescue_vslam.scenario",
                                     description="Generate a seeded rescue scenario with ground truth.")
    parser.add_argument("--seed", type=int, default=0, help="scenario seed (integer >= 0)")
    parser.add_argument("--out", required=True, help="output folder (made atomically)")
    parser.add_argument("--frames", type=int, default=None,
                        help="frames to render (default: the route's natural length)")
    parser.add_argument("--video", default=None,
                        help="static-camera pedestrian video to cut people from (vtest.avi)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a scenario already in --out")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    from rescue_vslam.scenario.generator import generate

    def progress(done: int, total: int) -> None:
        if not args.quiet and (done == total or done % 25 == 0):
            sys.stderr.write("\rrendering %d/%d" % (done, total))
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    try:
        info = generate(args.out, seed=args.seed, frames=args.frames, video=args.video,
                        overwrite=args.overwrite, progress=progress)
    except InputError as exc:
        sys.stderr.write("error: %s\n" % exc)
        return 2
    standing = sum(1 for p in info.people if p["kind"] == "standing")
    print("scenario=%s seed=%d frames=%d people=%d standing=%d walking=%d camera_height_m=%.3f "
          "path_length_m=%.2f render_s=%.2f ms_per_frame=%.1f total_s=%.2f"
          % (info.out_dir, info.seed, info.frames, len(info.people), standing,
             len(info.people) - standing, info.camera_height_m, info.path_length_m,
             info.render_seconds, 1000.0 * info.render_seconds / max(1, info.frames),
             info.total_seconds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
