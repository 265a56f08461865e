"""The evaluation set: seeded road and indoor sequences, rendered on first use into
``.cache/evalset/<name>/`` in the KITTI clip's layout (``image_l/000000.png ...``, ``calib.txt``
with P0, ``poses.txt`` camera-to-world ground truth) plus ``sequence.json``. A folder is
rendered again only when its stamp (the generators' source and the sequence's spec) changes.

    ./rescue env python -m bench.evalset.sequences [--only NAME,...] [--jobs 2]   # render
"""

import argparse
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
import time
from typing import Dict, List, NamedTuple, Optional, Sequence, Union

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CACHE = os.path.join(ROOT, ".cache", "evalset")
FORMAT = 1

from bench.evalset import indoor, road  # noqa: E402

Spec = Union[road.RoadSpec, indoor.IndoorSpec]


class Entry(NamedTuple):
    name: str
    family: str            # "road" or "indoor"
    spec: Spec


def _r(name: str, seed: int, **kw) -> Entry:
    return Entry(name, "road", road.RoadSpec(seed=seed, **kw))


def _i(name: str, seed: int, **kw) -> Entry:
    return Entry(name, "indoor", indoor.IndoorSpec(seed=seed, **kw))


SEQUENCES = (
    _r("road_c30", 1, curves=(30.0,)),
    _r("road_c45_fast", 2, curves=(45.0,), speed=(11.0, 14.0)),
    _r("road_c60_stop", 3, curves=(-60.0,), stops=1),
    _r("road_c90", 4, curves=(90.0,)),
    _r("road_c90_5hz", 5, curves=(-90.0,), fps=5.0, frames=100),
    _r("road_c120", 6, curves=(120.0,), speed=(5.0, 8.0)),
    _r("road_c120_5hz", 7, curves=(-120.0,), fps=5.0, frames=100, speed=(5.0, 8.0)),
    _r("road_s60_45", 8, curves=(60.0, -45.0), frames=200),
    _r("road_c75_vga", 9, curves=(-75.0,), camera="vga"),
    _r("road_c45_vga_5hz", 10, curves=(45.0,), camera="vga", fps=5.0, frames=100),
    _r("road_c90_dusk", 11, curves=(90.0,), light="dusk"),
    _r("road_c30_stopgo", 12, curves=(-30.0,), stops=2, speed=(4.0, 12.0), frames=200),
    _r("road_c105_overcast_vga", 13, curves=(105.0,), camera="vga", light="overcast"),
    _i("indoor_c1_corridor", 1, kind="corridor", frames=250),
    _i("indoor_c2_corridor_5hz", 2, kind="corridor", fps=5.0, frames=125),
    _i("indoor_c3_dim", 3, kind="corridor", frames=250, light="dim"),
    _i("indoor_r1_room", 4, kind="room", frames=250),
    _i("indoor_r2_room", 5, kind="room", frames=250),
    _i("indoor_r3_room_5hz", 6, kind="room", fps=5.0, frames=125),
    _i("indoor_s1_spin", 7, kind="spin", spin_deg=90.0, frames=250),
    _i("indoor_s2_spin180", 8, kind="spin", spin_deg=180.0, frames=250),
    _i("indoor_s3_spin360", 9, kind="spin", spin_deg=360.0, frames=250),
    _i("indoor_s4_spin_5hz", 10, kind="spin", spin_deg=90.0, fps=5.0, frames=125),
)
BY_NAME = {e.name: e for e in SEQUENCES}
QUICK = ("road_c45_fast", "indoor_s1_spin", "road_c90_5hz")
QUICK_FRAMES = 60

SOURCES = ("bench/evalset/boxworld.py", "bench/evalset/road.py", "bench/evalset/indoor.py",
           "src/rescue_vslam/scenario/plan.py", "src/rescue_vslam/scenario/render.py",
           "src/rescue_vslam/scenario/route.py", "src/rescue_vslam/scenario/textures.py",
           "src/rescue_vslam/scenario/generator.py")


def entry(name: str) -> Entry:
    if name not in BY_NAME:
        raise ValueError("unknown evalset sequence %r (known: %s)" % (name, ", ".join(BY_NAME)))
    return BY_NAME[name]


def stamp(e: Entry) -> str:
    h = hashlib.sha256()
    h.update(("format %d\n%s\n%r\n" % (FORMAT, e.family, tuple(e.spec))).encode())
    for rel in SOURCES:
        with open(os.path.join(ROOT, rel), "rb") as handle:
            h.update(handle.read())
    return h.hexdigest()[:16]


class Built(NamedTuple):
    K: np.ndarray
    poses: np.ndarray
    frames: int
    fps: float
    render: object          # callable k -> grey uint8


def build(e: Entry) -> Built:
    """The sequence ready to render (no files)."""
    if e.family == "road":
        r = road.build(e.spec)
        return Built(r.cam.K, r.poses, len(r.poses), e.spec.fps, lambda k: road.frame(r, k))
    s = indoor.build(e.spec)
    K = np.array([[s.scene.cam.fx, 0, s.scene.cam.cx], [0, s.scene.cam.fy, s.scene.cam.cy],
                  [0, 0, 1.0]])
    return Built(K, s.poses, len(s.poses), e.spec.fps, lambda k: indoor.frame(s, k))


def folder(name: str, cache: str = CACHE) -> str:
    return os.path.join(cache, name)


def is_current(e: Entry, cache: str = CACHE) -> bool:
    try:
        with open(os.path.join(folder(e.name, cache), "sequence.json")) as handle:
            return json.load(handle).get("stamp") == stamp(e)
    except (OSError, ValueError):
        return False


def write_sequence(e: Entry, out_dir: str, frames: Optional[int] = None, first: int = 0) -> dict:
    """Render ``e`` (``frames`` frames from frame ``first``; all by default) into ``out_dir``
    (made or replaced). A part keeps the whole sequence's poses (the truth of its frames)."""
    t0 = time.perf_counter()
    b = build(e)
    if not 0 <= first < b.frames:
        raise ValueError("%s has %d frames, no frame %d" % (e.name, b.frames, first))
    n = b.frames - first if frames is None else min(frames, b.frames - first)
    parent = os.path.dirname(os.path.abspath(out_dir))
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".%s." % os.path.basename(out_dir), dir=parent)
    try:
        os.makedirs(os.path.join(tmp, "image_l"))
        for k in range(n):
            cv2.imwrite(os.path.join(tmp, "image_l", "%06d.png" % k), b.render(first + k),
                        [cv2.IMWRITE_PNG_COMPRESSION, 1])
        P0 = np.hstack([b.K, np.zeros((3, 1))])
        with open(os.path.join(tmp, "calib.txt"), "w") as handle:
            handle.write("P0: " + " ".join("%.12e" % v for v in P0.ravel()) + "\n")
        with open(os.path.join(tmp, "poses.txt"), "w") as handle:
            for T in b.poses[first:first + n]:
                handle.write(" ".join("%.9e" % v for v in T[:3].ravel()) + "\n")
        info = {"name": e.name, "family": e.family, "spec": e.spec._asdict(),
                "stamp": stamp(e), "frames": n, "first": first, "fps": b.fps,
                "path_length_m": road.path_length(b.poses[first:first + n]),
                "turn_deg": road.total_turn_deg(b.poses[first:first + n]),
                "render_s": round(time.perf_counter() - t0, 2)}
        with open(os.path.join(tmp, "sequence.json"), "w") as handle:
            json.dump(info, handle, indent=1, sort_keys=True)
        if os.path.isdir(out_dir):
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return info


def _render_one(name: str, cache: str) -> str:
    cv2.setNumThreads(1)
    e = entry(name)
    info = write_sequence(e, folder(name, cache))
    return "%s: %d frames, %.0f m, turn %.0f deg, %.0f s" % (
        name, info["frames"], info["path_length_m"], info["turn_deg"], info["render_s"])


def ensure(names: Sequence[str], cache: str = CACHE, jobs: int = 2, log=None) -> Dict[str, str]:
    """Render every sequence of ``names`` whose cache folder is missing or stale; returns
    name -> folder."""
    todo = [n for n in names if not is_current(entry(n), cache)]
    if todo:
        if log:
            log("evalset: rendering %d sequences into %s" % (len(todo), cache))
        if jobs > 1 and len(todo) > 1:
            import multiprocessing
            with multiprocessing.get_context("spawn").Pool(min(jobs, len(todo))) as pool:
                for line in pool.starmap(_render_one, [(n, cache) for n in todo]):
                    if log:
                        log("  rendered " + line)
        else:
            for n in todo:
                line = _render_one(n, cache)
                if log:
                    log("  rendered " + line)
    return {n: folder(n, cache) for n in names}


def read_info(path: str) -> dict:
    with open(os.path.join(path, "sequence.json")) as handle:
        return json.load(handle)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="render the evaluation set into .cache/evalset")
    ap.add_argument("--only", help="comma-separated sequence names (default: all)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--list", action="store_true", help="list the sequences and exit")
    args = ap.parse_args(argv)
    if args.list:
        for e in SEQUENCES:
            print(e.name)
        return 0
    try:
        names = [n for n in args.only.split(",") if n] if args.only else [e.name for e in SEQUENCES]
        for n in names:
            entry(n)
        if args.jobs < 1:
            raise ValueError("--jobs must be at least 1, got %d" % args.jobs)
        ensure(names, jobs=args.jobs, log=lambda s: print(s, file=sys.stderr))
    except (ValueError, OSError) as exc:
        print("error: %s" % exc, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
