"""KITTI-like road sequences: a car's camera (1.65 m up, looking ahead) drives the right lane
of a road that runs straight, bends by the curves asked for (30-120 degrees, radius 14-35 m)
and runs straight again, past facades (textured boxes with windows, doors and signs), trees
(a trunk box under a canopy box) and parked cars (a body box under a cabin box), changing
speed, slowing in the curves and stopping where asked. Everything random comes from the seed;
the ground truth is the exact camera pose of every frame (first camera = identity).

Plan coordinates (x, z) are the world's ground plane; heading ``yaw`` looks along
(sin yaw, cos yaw), so a positive curve angle turns right."""

import math
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import cv2
import numpy as np

from bench.evalset import boxworld as bw
from rescue_vslam.scenario.textures import noise, specks

KITTI_CAMERA = bw.Camera(707.0912, 707.0912, 601.8873, 183.1104, 1226, 370)
VGA_CAMERA = bw.Camera(525.0, 525.0, 319.5, 239.5, 640, 480)
CAMERA_HEIGHT = 1.65
LANE = 1.75             # the camera drives this far right of the centre line
ACCEL = 1.8             # m/s^2, speeding up and braking
LATERAL_ACCEL = 2.5     # m/s^2 in curves
DS = 0.05               # metres between centre-line samples
FACADE_PPM, CAR_PPM, TREE_PPM, GROUND_PPM = 24.0, 48.0, 40.0, 40.0


class RoadSpec(NamedTuple):
    seed: int
    curves: Tuple[float, ...] = (90.0,)     # degrees, signed (positive: right)
    speed: Tuple[float, float] = (7.0, 10.0)  # cruising speed range, m/s (drawn per leg)
    stops: int = 0                          # full stops on the straights
    fps: float = 10.0
    frames: int = 150
    camera: str = "kitti"                   # "kitti" (1226x370) or "vga" (640x480)
    light: str = "day"                      # "day", "overcast" or "dusk"


class Road(NamedTuple):
    world: bw.World
    cam: bw.Camera
    poses: np.ndarray           # (n, 4, 4) camera-to-world, first = identity
    raw_poses: np.ndarray       # (n, 4, 4) in the render world
    centre: np.ndarray          # (m, 2) centre-line samples
    heading: np.ndarray         # (m,) their headings
    effects: dict               # camera effects: gain per frame, gamma, noise, blur
    curve_deg: List[float]      # each curve as built


def centre_line(rng: np.random.Generator, curves: Sequence[float], length_after: float
                ) -> Tuple[np.ndarray, np.ndarray, List[Tuple[float, float]], List[float]]:
    """Samples every DS metres from 40 m before the start: points, headings, the arc-length
    intervals of the curves and their radii. s = 0 at the camera's start."""
    pieces = [("straight", 40.0 + float(rng.uniform(15.0, 35.0)))]
    radii = []
    for i, c in enumerate(curves):
        r = float(rng.uniform(14.0, 35.0)) if abs(c) > 80 else float(rng.uniform(18.0, 35.0))
        radii.append(r)
        pieces.append(("arc", math.radians(c), r))
        pieces.append(("straight", float(rng.uniform(20.0, 40.0)) if i < len(curves) - 1
                       else length_after))
    pts, hdg = [np.zeros(2)], [0.0]
    curve_s = []
    s = -40.0
    for piece in pieces:
        if piece[0] == "straight":
            n = int(round(piece[1] / DS))
            for _ in range(n):
                y = hdg[-1]
                pts.append(pts[-1] + DS * np.array([math.sin(y), math.cos(y)]))
                hdg.append(y)
            s += n * DS
        else:
            angle, r = piece[1], piece[2]
            n = int(round(abs(angle) * r / DS))
            s0 = s
            for _ in range(n):
                y = hdg[-1] + angle / n / 2.0
                pts.append(pts[-1] + DS * np.array([math.sin(y), math.cos(y)]))
                hdg.append(hdg[-1] + angle / n)
            s += n * DS
            curve_s.append((s0, s))
    pts = np.array(pts) - np.array([0.0, 40.0])   # s = 0 at the origin
    return pts, np.array(hdg), curve_s, radii


def speed_profile(rng: np.random.Generator, spec: RoadSpec, curve_s, radii, total_s: float
                  ) -> Tuple[np.ndarray, float]:
    """Arc length of the camera at each frame, by simulating the drive (10 ms steps): a
    cruising speed drawn per 40 m, slower in curves, ``spec.stops`` stops on straights."""
    dt = 0.01
    leg = 40.0
    cruise = rng.uniform(spec.speed[0], spec.speed[1], int(total_s / leg) + 4)
    stops = []
    straight_spots = [s for s in np.arange(15.0, total_s * 0.7, 5.0)
                      if all(not (a - 15 < s < b + 5) for a, b in curve_s)]
    if spec.stops and straight_spots:
        picks = rng.choice(len(straight_spots), size=min(spec.stops, len(straight_spots)),
                           replace=False)
        stops = sorted(float(straight_spots[i]) for i in picks)
        stops = [s for i, s in enumerate(stops) if i == 0 or s - stops[i - 1] > 20.0]
    holds = [float(rng.uniform(1.5, 3.0)) for _ in stops]

    def limit(s: float) -> float:
        v = float(cruise[min(int(max(s, 0.0) / leg), len(cruise) - 1)])
        for (a, b), r in zip(curve_s, radii):
            vc = math.sqrt(LATERAL_ACCEL * r)
            if a <= s <= b:
                v = min(v, vc)
            elif s < a:  # brake before the curve
                v = min(v, math.sqrt(vc * vc + 2 * ACCEL * (a - s)))
        return v

    s, v, t = 0.0, float(rng.uniform(0.6, 1.0)) * limit(0.0), 0.0
    out = [0.0]
    frame_dt = 1.0 / spec.fps
    next_frame = frame_dt
    stop_i, hold_left = 0, 0.0
    while len(out) < spec.frames:
        if hold_left > 0:
            hold_left -= dt
            v = 0.0
        else:
            target = limit(s)
            if stop_i < len(stops):
                d = stops[stop_i] - s
                target = min(target, math.sqrt(max(0.0, 2 * ACCEL * d)))
                if d <= 0.05 and v < 0.3:
                    hold_left = holds[stop_i]
                    stop_i += 1
                    v = 0.0
            v = min(target, v + ACCEL * dt) if target > v else max(target, v - 2 * ACCEL * dt)
            s += v * dt
        t += dt
        if t >= next_frame - 1e-9:
            out.append(s)
            next_frame += frame_dt
    return np.array(out), s


# --- textures ------------------------------------------------------------------------------

def _grey_noise(h: int, w: int, rng, scales, amp: float) -> np.ndarray:
    return amp * noise(h, w, rng, scales)


def facade_texture(w_m: float, h_m: float, rng: np.random.Generator) -> np.ndarray:
    ppm = FACADE_PPM
    w, h = max(8, int(round(w_m * ppm))), max(8, int(round(h_m * ppm)))
    base = float(rng.uniform(70, 200))
    tex = base + _grey_noise(h, w, rng, ((2, 0.3), (8, 0.5), (40, 1.0)), 40.0)
    style = rng.random()
    if style < 0.3:    # brick or stone courses
        course = int(rng.integers(3, 7))
        tex[::course] -= 25
        tex += specks(h, w, rng, 0.01, 30.0)
    storey = float(rng.uniform(2.8, 3.6))
    win_w, win_h = float(rng.uniform(0.9, 1.6)), float(rng.uniform(1.1, 1.8))
    pitch = float(rng.uniform(win_w + 0.8, win_w + 2.5))
    dark = base < 120
    n_storeys = int(h_m / storey)
    for k in range(n_storeys):
        top_m = h_m - (k + 1) * storey + (storey - win_h) * 0.6   # rows count from the roof
        y0 = int(top_m * ppm)
        y1 = int((top_m + win_h) * ppm)
        if k == 0 and rng.random() < 0.6:   # a ground floor of shop windows and doors
            x = float(rng.uniform(0.3, 1.5))
            while x + 2.0 < w_m:
                ww = float(rng.uniform(1.0, 3.5))
                val = float(rng.uniform(20, 90))
                cv2.rectangle(tex, (int(x * ppm), int((h_m - 2.6) * ppm)),
                              (int(min(x + ww, w_m - 0.2) * ppm), h - 1), val, -1)
                cv2.rectangle(tex, (int(x * ppm), int((h_m - 2.6) * ppm)),
                              (int(min(x + ww, w_m - 0.2) * ppm), h - 1), base + 40, 2)
                if rng.random() < 0.4:   # a sign above it
                    sy = int((h_m - 3.2) * ppm)
                    cv2.rectangle(tex, (int(x * ppm), sy), (int((x + ww) * ppm), sy + 10),
                                  float(rng.uniform(0, 255)), -1)
                x += ww + float(rng.uniform(0.5, 2.0))
            continue
        x = float(rng.uniform(0.4, pitch))
        while x + win_w < w_m - 0.3:
            val = float(rng.uniform(15, 70) if not dark else rng.uniform(120, 220))
            if rng.random() < 0.15:
                val = float(rng.uniform(150, 240))    # a lit or reflecting pane
            p0, p1 = (int(x * ppm), y0), (int((x + win_w) * ppm), y1)
            cv2.rectangle(tex, (p0[0] - 2, p0[1] - 2), (p1[0] + 2, p1[1] + 2),
                          min(255.0, base + 50), -1)
            cv2.rectangle(tex, p0, p1, val, -1)
            if rng.random() < 0.5:   # a mullion
                cv2.line(tex, ((p0[0] + p1[0]) // 2, p0[1]), ((p0[0] + p1[0]) // 2, p1[1]),
                         base + 30, 1)
            x += pitch
    return np.clip(tex, 0, 255).astype(np.float32)


def roof_texture(w_m: float, h_m: float, rng: np.random.Generator, ppm: float) -> np.ndarray:
    w, h = max(4, int(w_m * ppm / 4)), max(4, int(h_m * ppm / 4))
    tex = float(rng.uniform(60, 140)) + _grey_noise(h, w, rng, ((2, 0.5), (8, 1.0)), 30.0)
    return cv2.resize(np.clip(tex, 0, 255).astype(np.float32), (4 * w, 4 * h))


def car_texture(w_m: float, h_m: float, side: int, body: float, rng, cabin: bool) -> np.ndarray:
    ppm = CAR_PPM
    w, h = max(4, int(round(w_m * ppm))), max(4, int(round(h_m * ppm)))
    tex = body + _grey_noise(h, w, rng, ((2, 0.2), (6, 0.3), (24, 1.0)), 18.0)
    if cabin:   # windows all round
        cv2.rectangle(tex, (int(0.12 * w), int(0.12 * h)), (int(0.88 * w), h - 2),
                      float(rng.uniform(20, 60)), -1)
        if side in (0, 2):
            cv2.line(tex, (w // 2, int(0.12 * h)), (w // 2, h - 2), body, 3)
    else:
        if side in (0, 2):   # wheels and a door line on the long sides
            r = int(0.33 * ppm)
            for cx in (int(0.2 * w), int(0.8 * w)):
                cv2.circle(tex, (cx, h - 2), r, 15.0, -1)
                cv2.circle(tex, (cx, h - 2), r // 2, 120.0, -1)
            cv2.line(tex, (w // 2, 2), (w // 2, int(0.7 * h)), body * 0.6, 2)
            cv2.rectangle(tex, (int(0.3 * w), int(0.3 * h)), (int(0.36 * w), int(0.36 * h)),
                          body * 0.5, -1)
        else:                # lights and a plate at the ends
            for cx in (int(0.15 * w), int(0.85 * w)):
                cv2.rectangle(tex, (cx - 8, int(0.2 * h)), (cx + 8, int(0.4 * h)), 230.0, -1)
            cv2.rectangle(tex, (w // 2 - 12, int(0.5 * h)), (w // 2 + 12, int(0.65 * h)),
                          235.0, -1)
            cv2.rectangle(tex, (w // 2 - 9, int(0.54 * h)), (w // 2 + 9, int(0.61 * h)),
                          30.0, -1)
    return np.clip(tex, 0, 255).astype(np.float32)


def canopy_texture(w_m: float, h_m: float, rng) -> np.ndarray:
    w, h = max(8, int(round(w_m * TREE_PPM))), max(8, int(round(h_m * TREE_PPM)))
    base = float(rng.uniform(50, 110))
    tex = base + _grey_noise(h, w, rng, ((2, 1.0), (5, 0.8), (20, 0.6)), 90.0)
    tex += specks(h, w, rng, 0.02, 60.0)
    return np.clip(tex, 0, 255).astype(np.float32)


def bark_texture(w_m: float, h_m: float, rng) -> np.ndarray:
    w, h = max(4, int(round(w_m * TREE_PPM))), max(8, int(round(h_m * TREE_PPM)))
    tex = float(rng.uniform(35, 80)) + _grey_noise(h, w, rng, ((2, 1.0), (6, 0.5)), 40.0)
    tex += 15.0 * np.sin(np.arange(w) * rng.uniform(0.8, 1.6))[None, :]
    return np.clip(tex, 0, 255).astype(np.float32)


def ground_texture(rng: np.random.Generator, size: int = 1024) -> np.ndarray:
    """A tile (wrapping) of asphalt with patches, cracks and worn markings."""
    base = float(rng.uniform(85, 125))
    tex = base + _grey_noise(size, size, rng, ((1, 0.5), (3, 0.6), (12, 0.4), (64, 0.6)), 36.0)
    tex += specks(size, size, rng, 0.004, 40.0)
    for _ in range(int(rng.integers(10, 25))):      # repaired patches
        c = tuple(int(v) for v in rng.integers(0, size, 2))
        axes = tuple(int(v) for v in rng.integers(15, 90, 2))
        cv2.ellipse(tex, c, axes, float(rng.uniform(0, 180)), 0, 360,
                    base + float(rng.uniform(-25, 25)), -1)
    for _ in range(int(rng.integers(15, 40))):      # cracks
        p = rng.integers(0, size, 2).astype(float)
        for _ in range(int(rng.integers(4, 12))):
            q = p + rng.normal(0, 12, 2)
            cv2.line(tex, tuple(int(v) for v in p), tuple(int(v) for v in q), base - 40, 1)
            p = q
    for _ in range(int(rng.integers(4, 10))):       # worn paint
        c = tuple(int(v) for v in rng.integers(0, size, 2))
        cv2.rectangle(tex, c, (c[0] + int(rng.integers(6, 14)), c[1] + int(rng.integers(40, 120))),
                      base + 70, -1)
    tex = cv2.GaussianBlur(tex, (0, 0), 0.6)
    return np.clip(tex, 0, 255).astype(np.float32)


def sky_texture(rng: np.random.Generator, light: str) -> np.ndarray:
    h, w = 256, 1024
    top = {"day": 200.0, "overcast": 215.0, "dusk": 120.0}[light]
    grad = np.linspace(top, top + 25.0, h, dtype=np.float32)[:, None]
    clouds = noise(h, w + 64, rng, ((8, 0.4), (32, 1.0), (96, 1.0)))[:, :w]
    amp = {"day": 60.0, "overcast": 25.0, "dusk": 40.0}[light]
    return np.clip(grad + amp * clouds, 0, 255).astype(np.float32)


# --- the world -----------------------------------------------------------------------------

def _min_dist(centre: np.ndarray, pts: np.ndarray) -> float:
    d = np.linalg.norm(centre[None, :, :] - np.asarray(pts)[:, None, :], axis=2)
    return float(d.min())


def _footprint(c: np.ndarray, yaw: float, length: float, width: float) -> np.ndarray:
    f = np.array([math.sin(yaw), math.cos(yaw)])
    r = np.array([math.cos(yaw), -math.sin(yaw)])
    return np.array([c + a * f * length / 2 + b * r * width / 2
                     for a in (-1, 1) for b in (-1, 1)] + [c])


def build_world(rng: np.random.Generator, centre: np.ndarray, heading: np.ndarray,
                light: str) -> Tuple[List[bw.Face], List[str]]:
    """Facades, trees and parked cars along both sides of the centre line."""
    faces, kinds = [], []
    coarse = centre[::20]            # 1 m apart, for the clearance checks
    m = len(centre)

    def at(s_idx: int, side: float, off: float):
        i = int(np.clip(s_idx, 0, m - 1))
        y = float(heading[i])
        r = np.array([math.cos(y), -math.sin(y)])
        return centre[i] + side * off * r, y

    def add(box: List[bw.Face], kind: str):
        faces.extend(box)
        kinds.extend([kind] * len(box))

    density = {"trees": float(rng.uniform(0.3, 0.9)), "cars": float(rng.uniform(0.3, 0.85)),
               "gap": float(rng.uniform(0.1, 0.4))}
    per_m = int(round(1.0 / DS))
    for side in (-1.0, 1.0):
        # facades
        i = 0
        while i < m:
            length = float(rng.uniform(8.0, 24.0))
            depth = float(rng.uniform(6.0, 12.0))
            setback = float(rng.uniform(7.5, 11.0))
            height = float(rng.uniform(5.0, 17.0))
            mid = i + int(length / 2 * per_m)
            c, y = at(mid, side, setback + depth / 2)
            if rng.random() > density["gap"] and \
                    _min_dist(coarse, _footprint(c, y, length, depth)) > 6.5:
                texs = {}

                def tex(w_m, h_m, k, _texs=texs):
                    if k == 4:
                        return roof_texture(w_m, h_m, rng, FACADE_PPM)
                    return facade_texture(w_m, h_m, rng)
                add(bw.box_faces(c, y, length, depth, height, tex, FACADE_PPM), "facade")
            i += int((length + float(rng.uniform(0.0, 6.0))) * per_m)
        # trees
        i = int(rng.uniform(0, 10) * per_m)
        while i < m:
            if rng.random() < density["trees"]:
                off = float(rng.uniform(5.0, 6.3))
                c, y = at(i, side, off)
                if _min_dist(coarse, [c]) > 4.6:
                    trunk_h = float(rng.uniform(2.0, 3.2))
                    wc, hc = float(rng.uniform(2.2, 4.0)), float(rng.uniform(2.0, 3.5))
                    add(bw.box_faces(c, y + float(rng.uniform(-0.5, 0.5)), 0.35, 0.35, trunk_h,
                                     lambda w_m, h_m, k: bark_texture(w_m, h_m, rng), TREE_PPM),
                        "tree")
                    add(bw.box_faces(c, y + float(rng.uniform(-0.5, 0.5)), wc, wc, hc,
                                     lambda w_m, h_m, k: canopy_texture(w_m, h_m, rng), TREE_PPM,
                                     base=trunk_h), "tree")
            i += int(rng.uniform(7.0, 14.0) * per_m)
        # parked cars
        i = int(rng.uniform(0, 6) * per_m)
        while i < m:
            length = float(rng.uniform(3.8, 4.8))
            if rng.random() < density["cars"]:
                c, y = at(i, side, float(rng.uniform(3.4, 3.9)))
                if _min_dist(coarse, _footprint(c, y, length, 1.8)) > 2.2:
                    body = float(rng.uniform(30, 225))
                    add(bw.box_faces(c, y, length, 1.8, 0.75,
                                     lambda w_m, h_m, k: car_texture(w_m, h_m, k, body, rng, False),
                                     CAR_PPM, base=0.25), "car")
                    add(bw.box_faces(c + 0.1 * np.array([math.sin(y), math.cos(y)]), y,
                                     length * 0.55, 1.6, 0.6,
                                     lambda w_m, h_m, k: car_texture(w_m, h_m, k, body, rng, True),
                                     CAR_PPM, base=1.0), "car")
            i += int((length + float(rng.uniform(0.8, 6.0))) * per_m)
    return faces, kinds


def _shades(faces: List[bw.Face], rng: np.random.Generator, light: str) -> np.ndarray:
    az = float(rng.uniform(0, 2 * math.pi))
    el = math.radians(float(rng.uniform(25, 60)))
    sun = np.array([math.cos(el) * math.sin(az), -math.sin(el), math.cos(el) * math.cos(az)])
    ambient = {"day": 0.5, "overcast": 0.8, "dusk": 0.6}[light]
    out = []
    for fc in faces:
        n = np.cross(fc.u, fc.v)
        n = n / np.linalg.norm(n)
        out.append(ambient + (1 - ambient) * max(0.0, float(np.dot(n, sun))))
    return np.array(out, np.float32)


def yaw_pose(x: float, z: float, yaw: float, height: float, pitch: float = 0.0,
             roll: float = 0.0) -> np.ndarray:
    """Camera-to-world pose at plan (x, z), ``height`` above the ground, heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    Ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    cp, sp = math.cos(pitch), math.sin(pitch)
    Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    cr, sr = math.cos(roll), math.sin(roll)
    Rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Ry @ Rx @ Rz
    T[:3, 3] = [x, -height, z]
    return T


def build(spec: RoadSpec) -> Road:
    layout_ss, texture_ss, drive_ss, camera_ss = np.random.SeedSequence(
        [23, int(spec.seed)]).spawn(4)
    lrng, trng = np.random.default_rng(layout_ss), np.random.default_rng(texture_ss)
    drng, crng = np.random.default_rng(drive_ss), np.random.default_rng(camera_ss)
    cam = KITTI_CAMERA if spec.camera == "kitti" else VGA_CAMERA
    # the furthest the drive can go: top speed for the whole time, plus a view ahead
    reach = spec.speed[1] * spec.frames / spec.fps + 10.0
    centre, hdg, curve_s, radii = centre_line(lrng, spec.curves, reach + 80.0)
    # the camera's lane: LANE right of the centre line
    right = np.stack([np.cos(hdg), -np.sin(hdg)], axis=1)
    lane = centre + LANE * right
    lane_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(lane, axis=0), axis=1))])
    centre_s = np.arange(len(centre)) * DS - 40.0
    lane_s = lane_s - np.interp(0.0, centre_s, lane_s)
    # the curves in the lane's arc length (a lane is shorter inside a curve)
    curve_lane = [(float(np.interp(a, centre_s, lane_s)), float(np.interp(b, centre_s, lane_s)))
                  for a, b in curve_s]
    radii_lane = [r - LANE * math.copysign(1.0, c) for r, c in zip(radii, spec.curves)]
    s_frames, _ = speed_profile(drng, spec, curve_lane, radii_lane, reach)
    xs = np.interp(s_frames, lane_s, lane[:, 0])
    zs = np.interp(s_frames, lane_s, lane[:, 1])
    ys = np.interp(s_frames, lane_s, np.unwrap(hdg))
    # a little pitch and roll from the suspension, a few millimetres of bounce
    t = np.arange(len(s_frames)) / spec.fps
    ph = crng.uniform(0, 2 * math.pi, 3)
    pitch = math.radians(0.3) * np.sin(2 * math.pi * 0.7 * t + ph[0])
    roll = math.radians(0.2) * np.sin(2 * math.pi * 0.45 * t + ph[1])
    bounce = 0.01 * np.sin(2 * math.pi * 1.1 * t + ph[2])
    raw = np.array([yaw_pose(x, z, y, CAMERA_HEIGHT + b, p, r)
                    for x, z, y, b, p, r in zip(xs, zs, ys, bounce, pitch, roll)])
    T0inv = np.linalg.inv(raw[0])
    poses = np.array([T0inv @ T for T in raw])
    faces, _ = build_world(trng, centre, hdg, spec.light)
    world = bw.World(faces, bw.pyramid(ground_texture(trng)), GROUND_PPM,
                     sky_texture(trng, spec.light), _shades(faces, trng, spec.light))
    n = len(s_frames)
    gain_base = {"day": 1.0, "overcast": 0.95, "dusk": 0.55}[spec.light]
    a1, T1, p1 = crng.uniform(0.03, 0.08), crng.uniform(6.0, 14.0), crng.uniform(0, 2 * math.pi)
    gain = gain_base * (1.0 + a1 * np.sin(2 * math.pi * t / T1 + p1))
    effects = {"gain": gain, "gamma": float(crng.uniform(0.8, 1.2)),
               "noise": float(crng.uniform(1.0, 3.0)) * (2.0 if spec.light == "dusk" else 1.0),
               "blur": float(crng.uniform(0.4, 0.8)),
               "vignette": float(crng.uniform(0.1, 0.3)), "seed": int(crng.integers(0, 2 ** 31))}
    built = [math.degrees(hdg[int(round((b + 40.0) / DS))] - hdg[int(round((a + 40.0) / DS))])
             for a, b in curve_s]
    return Road(world, cam, poses, raw, centre, hdg, effects, built)


def frame(road: Road, k: int) -> np.ndarray:
    """Frame k, grey uint8, camera effects included (deterministic per frame)."""
    e = road.effects
    img = bw.render(road.world, road.cam, road.raw_poses[k])
    rng = np.random.default_rng([e["seed"], k])
    return bw.camera_effects(img, rng, float(e["gain"][k]), e["gamma"], e["noise"], e["blur"],
                             bw.vignetting(road.cam, e["vignette"]))


def path_length(poses: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)))


def total_turn_deg(poses: np.ndarray) -> float:
    """Signed heading change from the first to the last pose (yaw about the y axis)."""
    f = poses[:, :3, 2]
    yaw = np.unwrap(np.arctan2(f[:, 0], f[:, 2]))
    return float(math.degrees(yaw[-1] - yaw[0]))
