"""Building a scenario from its seed, writing it (atomically) and reading it back.

World frame = the first camera's: x right, y down, z forward; the floor is the plane
y = +camera_height, the ceiling y = camera_height - ceiling_height. Plan coordinates (x, z)
map to it by the rigid motion that takes the first camera to the origin, looking along +z."""

import csv
import json
import math
import os
import shutil
import tempfile
import time
from typing import Callable, List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.scenario import people as ppl
from rescue_vslam.scenario import plan as pl
from rescue_vslam.scenario import render as rd
from rescue_vslam.scenario import route as rt
from rescue_vslam.scenario import sprites as sp

FORMAT_VERSION = 1
WIDTH, HEIGHT = 640, 480
FOCAL = 500.0
FPS = 10.0
PEOPLE_HEADER = ["frame", "person_id", "x", "y", "z", "x1", "y1", "x2", "y2", "visible", "moving"]
MIN_DURATION, MAX_DURATION = 20.0, 46.0   # seconds of the natural route
WALK_ANIMATION_HOLD = 2.4                 # frames a gait sprite stays at 1 m/s
# the frames are mostly sensor noise to a compressor: Huffman coding alone is smaller (about
# 460 KB a frame) and twice as fast (16 ms) as zlib's level 1 with its matching
PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY,
              cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY]


def camera() -> ppl.Camera:
    return ppl.Camera(FOCAL, FOCAL, (WIDTH - 1) / 2.0, (HEIGHT - 1) / 2.0, WIDTH, HEIGHT)


def intrinsics(cam: ppl.Camera) -> np.ndarray:
    return np.array([[cam.fx, 0.0, cam.cx], [0.0, cam.fy, cam.cy], [0.0, 0.0, 1.0]])


class ScenarioInfo(NamedTuple):
    """What ``generate`` made (and ``load`` reads back from scenario.json)."""
    out_dir: str
    seed: int
    frames: int
    natural_frames: int
    fps: float
    width: int
    height: int
    camera_height_m: float
    ceiling_height_m: float
    path_length_m: float
    K: np.ndarray
    walls: np.ndarray              # (N, 2, 2) world (x, z) endpoints
    people: List[dict]             # as in scenario.json
    reacquired: dict               # the person seen, lost while turning away, seen again
    render_seconds: Optional[float] = None   # only from generate: time spent rendering
    total_seconds: Optional[float] = None


class PersonRow(NamedTuple):
    frame: int
    person_id: int
    x: float
    y: float
    z: float
    box: Optional[Tuple[float, float, float, float]]
    visible: float
    moving: int


class Scenario(NamedTuple):
    """A scenario folder read back: ``frames`` are the image paths in order."""
    path: str
    frames: List[str]
    K: np.ndarray
    poses: np.ndarray              # (n, 4, 4) camera-to-world
    people: List[PersonRow]
    info: ScenarioInfo

    def image(self, k: int) -> np.ndarray:
        img = cv2.imread(self.frames[k], cv2.IMREAD_COLOR)
        if img is None:
            raise InputError("cannot read %s" % self.frames[k])
        return img

    def people_in(self, k: int) -> List[PersonRow]:
        return [row for row in self.people if row.frame == k]


class Built(NamedTuple):
    """A scene ready to render, with its world-frame ground truth."""
    scene: rd.Scene
    seed: int
    poses: np.ndarray              # (n, 4, 4) camera-to-world
    to_world: Callable             # plan (n, 2) -> world (n, 2) (x, z)
    natural_frames: int
    reacquired: dict
    video: str


def _choose_video(video: Optional[str]) -> str:
    path = video or sp.default_video()
    if not path:
        raise InputError("no pedestrian video for the scenario's people: pass --video "
                         "PATH/vtest.avi (or set %s)" % sp.VIDEO_ENV)
    if not os.path.isfile(path):
        raise InputError("video not found: %s" % path)
    return path


def _ping_pong(n: int, k: int) -> int:
    if n <= 1:
        return 0
    period = 2 * (n - 1)
    k %= period
    return k if k < n else period - k


def build_scene(seed: int = 0, frames: Optional[int] = None, video: Optional[str] = None) -> Built:
    """The scene of ``seed``; ``frames`` (default: the natural route's length) to render."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("seed must be an integer >= 0, got %r" % (seed,))
    if frames is not None and (isinstance(frames, bool) or int(frames) != frames or frames < 1):
        raise InputError("frames must be an integer >= 1, got %r" % (frames,))
    path = _choose_video(video)
    try:
        tracks = sp.load_tracks(path)
    except ValueError as exc:
        raise InputError(str(exc))
    if len(tracks) < 8:
        raise InputError("too few people found in %s (%d tracks)" % (path, len(tracks)))
    walker_tracks = [i for i, t in enumerate(tracks[:30]) if len(t.sprites) >= 12]
    if not walker_tracks:
        walker_tracks = list(range(min(8, len(tracks))))
    layout_ss, texture_ss, camera_ss = np.random.SeedSequence(int(seed)).spawn(3)
    rng = np.random.default_rng(layout_ss)
    cam = camera()
    found = None
    for _ in range(80):
        plan = pl.build_plan(rng)
        route = rt.plan_route(plan, rng)
        if route is None or not MIN_DURATION <= route.forward.duration <= MAX_DURATION:
            continue
        height = float(rng.uniform(0.4, 1.2))
        natural = int(math.floor(route.forward.duration * FPS + 1e-9)) + 1
        frame_t = np.arange(natural) / FPS
        every = rt.extended(route, 2 * route.forward.duration + 5.0)
        all_t = np.arange(int(every.duration * FPS)) / FPS
        people = ppl.place_people(plan, route, cam, height, rng, frame_t, all_t, every,
                                  len(tracks), walker_tracks)
        if people is not None:
            found = (plan, route, height, natural, people)
            break
    if found is None:
        raise RuntimeError("seed %d: no scenario fits (never seen)" % seed)
    plan, route, height, natural, people = found
    n = int(frames) if frames is not None else natural
    timeline = rt.extended(route, (n - 1) / FPS + 1.0)
    positions, yaws = timeline.at(np.arange(n) / FPS)
    # per-frame sprite of each person: still for standing, a gait cycle for walkers, mirrored
    # to walk the way they go
    sprite_frames, flips = {}, {}
    for p in people:
        track = tracks[p.track]
        if p.kind == "standing":
            best = max(range(len(track.sprites)),
                       key=lambda i: track.sprites[i].bgra.shape[0] * track.sprites[i].solidity)
            sprite_frames[p.pid] = np.array([best])
            continue
        hold = max(1.0, WALK_ANIMATION_HOLD / p.speed)
        t = np.arange(n) / FPS
        vel = p.velocity(t)
        speed = np.linalg.norm(vel, axis=1)
        idx = np.zeros(n, int)
        flip = np.zeros(n, bool)
        phase = 0.0
        state = False
        for k in range(n):
            if speed[k] > 0.05:
                phase += 1.0 / hold
            idx[k] = _ping_pong(len(track.sprites), int(phase))
            y = float(yaws[k])
            right = np.array([math.cos(y), -math.sin(y)])
            lateral = float(np.dot(vel[k], right))
            if track.direction != 0 and abs(lateral) > 0.3 * max(speed[k], 1e-9) and speed[k] > 0.05:
                state = (lateral > 0) != (track.direction > 0)
            flip[k] = state
        sprite_frames[p.pid] = idx
        flips[p.pid] = flip
    crng = np.random.default_rng(camera_ss)
    t = np.arange(n) / FPS
    a1, a2 = crng.uniform(0.04, 0.08), crng.uniform(0.02, 0.04)
    T1, T2 = crng.uniform(8.0, 15.0), crng.uniform(2.5, 4.5)
    ph1, ph2 = crng.uniform(0, 2 * math.pi, 2)
    exposure = 1.0 + a1 * np.sin(2 * math.pi * t / T1 + ph1) + a2 * np.sin(2 * math.pi * t / T2 + ph2)
    noise_sigma = float(crng.uniform(1.5, 3.0))
    noise_seed = int(crng.integers(0, 2 ** 31))
    atlas, light = rd.build_atlas(plan, np.random.default_rng(texture_ss))
    scene = rd.Scene(plan, atlas, cam, height, FPS, positions, yaws, people, tracks,
                     sprite_frames, flips, light, exposure, noise_seed, noise_sigma)
    p0, y0 = positions[0].copy(), float(yaws[0])
    c0, s0 = math.cos(y0), math.sin(y0)

    def to_world(pts) -> np.ndarray:
        d = np.asarray(pts, float).reshape(-1, 2) - p0[None, :]
        return np.stack([c0 * d[:, 0] - s0 * d[:, 1], s0 * d[:, 0] + c0 * d[:, 1]], axis=1)

    world = to_world(positions)
    poses = np.zeros((n, 4, 4))
    for k in range(n):
        a = float(yaws[k]) - y0
        c, s = math.cos(a), math.sin(a)
        poses[k] = [[c, 0, s, world[k, 0]], [0, 1, 0, 0.0], [-s, 0, c, world[k, 1]], [0, 0, 0, 1]]
    poses[0] = np.eye(4)
    arrive, away, back = route.look_away
    reacquired = {"person_id": 0, "seen_frame": int(round(arrive * FPS)),
                  "away_frame": int(round(away * FPS)), "back_frame": int(round(back * FPS))}
    return Built(scene, int(seed), poses, to_world, natural, reacquired, path)


# --- files ---------------------------------------------------------------------------------

def calib_text(K: np.ndarray) -> str:
    P = np.hstack([K, np.zeros((3, 1))])
    return "P0: " + " ".join("%.12e" % v for v in P.ravel()) + "\n"


def camera_info_text(K: np.ndarray, width: int, height: int, name: str = "rescue_scenario") -> str:
    def row(values) -> str:
        return "[" + ", ".join(_num(v) for v in values) + "]"
    P = np.hstack([K, np.zeros((3, 1))])
    return ("image_width: %d\nimage_height: %d\ncamera_name: %s\n"
            "camera_matrix:\n  rows: 3\n  cols: 3\n  data: %s\n"
            "distortion_model: plumb_bob\n"
            "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: %s\n"
            "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: %s\n"
            "projection_matrix:\n  rows: 3\n  cols: 4\n  data: %s\n"
            % (width, height, name, row(K.ravel()), row([0.0] * 5), row(np.eye(3).ravel()),
               row(P.ravel())))


def _num(v: float) -> str:
    return repr(float(v))


def poses_text(poses: np.ndarray) -> str:
    # (+ 0.0: no "-0.000000000e+00")
    return "".join(" ".join("%.9e" % (v + 0.0) for v in T[:3, :].ravel()) + "\n" for T in poses)


def _holds_scenario(path: str) -> bool:
    return os.path.isfile(os.path.join(path, "scenario.json"))


def _check_target(out_dir: str, overwrite: bool) -> None:
    if os.path.lexists(out_dir) and not os.path.isdir(out_dir):
        raise InputError("output path exists and is not a folder: %s" % out_dir)
    if os.path.isdir(out_dir) and os.listdir(out_dir):
        if not _holds_scenario(out_dir):
            raise InputError("output folder %s is not empty and holds no scenario: "
                             "not replacing it" % out_dir)
        if not overwrite:
            raise InputError("output folder %s already holds a scenario (use --overwrite)"
                             % out_dir)


def generate(out_dir: str, seed: int = 0, frames: Optional[int] = None,
             video: Optional[str] = None, overwrite: bool = False,
             progress: Optional[Callable[[int, int], None]] = None) -> ScenarioInfo:
    """Render scenario ``seed`` into ``out_dir`` (built in ``out_dir.tmp-XXXX`` beside it and
    renamed into place when complete). ``progress(done, total)`` is called per frame."""
    out_dir = os.path.abspath(out_dir)
    _check_target(out_dir, overwrite)
    started = time.perf_counter()
    built = build_scene(seed, frames, video)
    scene = built.scene
    parent = os.path.dirname(out_dir)
    try:
        os.makedirs(parent, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=os.path.basename(out_dir) + ".tmp-", dir=parent)
    except OSError as exc:
        raise InputError("cannot write in %s (%s)" % (parent, exc.strerror or exc))
    render_s = 0.0
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        os.makedirs(os.path.join(tmp, "images"))
        cam = scene.cam
        K = intrinsics(cam)
        rows = []
        for k in range(scene.frames):
            t0 = time.perf_counter()
            img, views = scene.render(k)
            render_s += time.perf_counter() - t0
            if not cv2.imwrite(os.path.join(tmp, "images", "%06d.png" % k), img, PNG_PARAMS):
                raise InputError("cannot write images in %s" % tmp)
            feet = built.to_world(np.array([v.foot for v in views]).reshape(-1, 2))
            for v, fw, p in zip(views, feet, scene.people):
                box = ["", "", "", ""] if v.box is None else ["%.2f" % b for b in v.box]
                rows.append([str(k), str(v.pid), "%.4f" % fw[0], "%.4f" % scene.h, "%.4f" % fw[1]]
                            + box + ["%.4f" % v.visible, "1" if p.kind == "walking" else "0"])
            if progress is not None:
                progress(k + 1, scene.frames)
        info = _info_dict(built, K)
        with open(os.path.join(tmp, "people.csv"), "w", newline="") as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(PEOPLE_HEADER)
            writer.writerows(rows)
        with open(os.path.join(tmp, "calib.txt"), "w") as handle:
            handle.write(calib_text(K))
        with open(os.path.join(tmp, "camera_info.yaml"), "w") as handle:
            handle.write(camera_info_text(K, cam.width, cam.height))
        with open(os.path.join(tmp, "poses.txt"), "w") as handle:
            handle.write(poses_text(built.poses))
        # scenario.json last: a folder holds a scenario once it is there
        with open(os.path.join(tmp, "scenario.json"), "w") as handle:
            json.dump(info, handle, indent=1)
            handle.write("\n")
        _replace(tmp, out_dir, overwrite)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    loaded = _read_info(out_dir)
    return loaded._replace(render_seconds=render_s, total_seconds=time.perf_counter() - started)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace(tmp: str, out_dir: str, overwrite: bool) -> None:
    """Rename ``tmp`` to ``out_dir``; an earlier scenario there goes only with ``overwrite``
    (moved aside first, removed once the new one is in place)."""
    _check_target(out_dir, overwrite)
    old = None
    if os.path.isdir(out_dir):
        if os.listdir(out_dir):
            old = tempfile.mkdtemp(prefix=os.path.basename(out_dir) + ".old-",
                                   dir=os.path.dirname(out_dir))
            os.rmdir(old)
            os.rename(out_dir, old)
        else:
            os.rmdir(out_dir)
    try:
        os.rename(tmp, out_dir)
    except OSError:
        if old is not None:
            os.rename(old, out_dir)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _info_dict(built: Built, K: np.ndarray) -> dict:
    scene = built.scene
    plan = scene.plan
    walls = built.to_world(plan.walls.reshape(-1, 2)).reshape(-1, 2, 2)
    world_pos = built.to_world(scene.positions)
    path_length = float(np.sum(np.linalg.norm(np.diff(world_pos, axis=0), axis=1)))
    people = []
    for p in scene.people:
        track = scene.tracks[p.track]
        first = int(scene.sprite_frames[p.pid][0])
        entry = {"id": p.pid, "kind": p.kind, "height_m": round(p.height, 4),
                 "path": [[round(float(v), 4) for v in q] for q in built.to_world(p.path)],
                 "region": int(plan.region_at(p.path[0])[0])}
        if p.kind == "walking":
            entry.update({"speed_mps": round(p.speed, 4), "pause_s": round(p.pause, 4),
                          "phase_s": round(p.phase, 4), "motion": "back_and_forth"})
        entry["sprite"] = {"video_frame": int(track.sprites[first].frame),
                           "video_box": [int(v) for v in track.sprites[first].box],
                           "track": int(p.track), "track_length": len(track.sprites)}
        people.append(entry)
    rooms = []
    for i, room in enumerate(plan.rooms):
        rooms.append({"region": 2 + i,
                      "corners": [[round(float(v), 4) for v in q] for q in built.to_world(room.corners)],
                      "door_centre": [round(float(v), 4) for v in built.to_world(room.door_centre)[0]],
                      "door_width_m": round(room.door_width, 4)})
    return {
        "format_version": FORMAT_VERSION,
        "seed": built.seed,
        "camera_height_m": round(scene.h, 6),
        "fps": scene.fps,
        "width": scene.cam.width,
        "height": scene.cam.height,
        "frames": scene.frames,
        "natural_frames": built.natural_frames,
        "path_length_m": round(path_length, 4),
        "K": [[float(v) for v in row] for row in K],
        "world_frame": "first camera: x right, y down, z forward; floor y = camera_height_m",
        "floor_y": round(scene.h, 6),
        "ceiling_y": round(scene.h - plan.ceiling_height, 6),
        "ceiling_height_m": round(plan.ceiling_height, 6),
        "floor_plan": {
            "walls": [[[float(a[0]), float(a[1])], [float(b[0]), float(b[1])]] for a, b in walls],
            "wall_format": "[[x1, z1], [x2, z2]] in the world frame, vertical from floor to ceiling",
            "corridor": [[round(float(v), 4) for v in q] for q in built.to_world(plan.corridor)],
            "corridor_width_m": round(plan.corridor_width, 4),
            "rooms": rooms,
        },
        "people": people,
        "reacquired": built.reacquired,
        "video": os.path.basename(built.video),
    }


def _read_info(path: str) -> ScenarioInfo:
    try:
        with open(os.path.join(path, "scenario.json")) as handle:
            data = json.load(handle)
    except (OSError, ValueError) as exc:
        raise InputError("not a scenario folder: %s (%s)" % (path, exc))
    walls = np.array(data["floor_plan"]["walls"], float).reshape(-1, 2, 2)
    return ScenarioInfo(path, int(data["seed"]), int(data["frames"]), int(data["natural_frames"]),
                        float(data["fps"]), int(data["width"]), int(data["height"]),
                        float(data["camera_height_m"]), float(data["ceiling_height_m"]),
                        float(data["path_length_m"]), np.array(data["K"], float), walls,
                        list(data["people"]), dict(data["reacquired"]))


def read_calib(path: str) -> np.ndarray:
    """K from a KITTI calib.txt (its P0 line)."""
    with open(path) as handle:
        for line in handle:
            if line.startswith("P0:"):
                P = np.array([float(v) for v in line[3:].split()]).reshape(3, 4)
                return P[:, :3]
    raise InputError("no P0 line in %s" % path)


def read_poses(path: str) -> np.ndarray:
    rows = np.loadtxt(path, ndmin=2)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    return poses


def read_people(path: str) -> List[PersonRow]:
    out = []
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        if header != PEOPLE_HEADER:
            raise InputError("%s: unexpected header %s" % (path, ",".join(header)))
        for r in reader:
            box = None if r[5] == "" else tuple(float(v) for v in r[5:9])
            out.append(PersonRow(int(r[0]), int(r[1]), float(r[2]), float(r[3]), float(r[4]),
                                 box, float(r[9]), int(r[10])))
    return out


def load(path: str) -> Scenario:
    """A scenario folder written by ``generate``."""
    info = _read_info(path)
    images = os.path.join(path, "images")
    frames = [os.path.join(images, "%06d.png" % k) for k in range(info.frames)]
    K = read_calib(os.path.join(path, "calib.txt"))
    poses = read_poses(os.path.join(path, "poses.txt"))
    people = read_people(os.path.join(path, "people.csv"))
    return Scenario(path, frames, K, poses, people, info)
