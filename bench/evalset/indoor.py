"""Indoor sequences on the rescue scenario's floor plans (``rescue_vslam.scenario``: corridor
and rooms, its textures, lamps and renderer; no people): a walk down the corridor, the
scenario's own room-to-room route (with its turns on the spot and its look away and back),
or a corridor walk that takes its first corner on the spot with an extra turn (a look
around, or a whole turn round). 640x480 at the frame rate asked for; grey frames, exact
ground-truth poses (first camera = identity, the scenario's world convention)."""

import math
from typing import List, NamedTuple, Optional

import cv2
import numpy as np

from rescue_vslam.scenario import plan as pl
from rescue_vslam.scenario import render as rd
from rescue_vslam.scenario import route as rt
from rescue_vslam.scenario.generator import camera as scenario_camera

KINDS = ("corridor", "room", "spin")


class IndoorSpec(NamedTuple):
    seed: int
    kind: str = "corridor"      # see KINDS
    fps: float = 10.0
    frames: int = 150
    speed: tuple = (0.7, 1.2)   # walking speed range, m/s
    spin_deg: float = 90.0      # "spin": the extra turn on the spot at the first corner
    light: str = "normal"       # "normal" or "dim" (darker, noisier)


class Indoor(NamedTuple):
    scene: rd.Scene
    poses: np.ndarray           # (n, 4, 4) camera-to-world, first = identity
    positions: np.ndarray       # (n, 2) plan
    yaws: np.ndarray            # (n,)
    height: float


def _corridor_route(plan: pl.Plan, rng: np.random.Generator, spec: IndoorSpec
                    ) -> Optional[rt.Timeline]:
    keep = float(rng.uniform(0.1, 0.35))
    line = rt.corridor_side(plan.corridor, -2 * keep)
    d0 = line[1] - line[0]
    d0 /= np.linalg.norm(d0)
    d1 = line[-1] - line[-2]
    d1 /= np.linalg.norm(d1)
    start = line[0] + d0 * 0.6
    end = line[-1] - d1 * 1.2
    pts = [start] + [p for p in line[1:-1]] + [end]
    speeds = [float(rng.uniform(*spec.speed)) for _ in range(len(pts) - 1)]
    b = rt._Builder(start, pl.heading(pts[1] - pts[0]))
    if spec.kind == "corridor":
        radii = [0.0] + [float(rng.uniform(0.8, 1.3)) for _ in pts[1:-1]] + [0.0]
        b.walk(np.array(pts), radii, speeds)
    else:   # "spin": stop at the first corner, turn there on the spot, and some more
        b.walk(np.array(pts[:2]), [0.0, 0.0], speeds[:1])
        b.pause(float(rng.uniform(0.3, 0.8)))
        rate = math.radians(float(rng.uniform(35.0, 50.0)))
        corner = (pl.heading(pts[2] - pts[1]) - b.yaw[-1] + math.pi) % (2 * math.pi) - math.pi
        extra = math.radians(spec.spin_deg)
        if spec.spin_deg >= 300:          # a whole turn round, then on round the corner
            b.turn(math.copysign(extra, corner) + corner, rate)
        else:                             # look the other way, then round the corner
            b.turn(-math.copysign(extra, corner), rate)
            b.pause(float(rng.uniform(0.3, 0.8)))
            b.turn(math.copysign(extra, corner) + corner, rate)
        b.pause(float(rng.uniform(0.2, 0.6)))
        radii = [0.0] + [float(rng.uniform(0.8, 1.3)) for _ in pts[2:-1]] + [0.0]
        b.walk(np.array(pts[1:]), radii, speeds[1:])
    b.pause(2.0)
    tl = b.timeline()
    if np.min(plan.clearance_at(tl.xy)) < 0.3:
        return None
    return tl


def build(spec: IndoorSpec) -> Indoor:
    if spec.kind not in KINDS:
        raise ValueError("unknown indoor kind %r (known: %s)" % (spec.kind, ", ".join(KINDS)))
    layout_ss, texture_ss, camera_ss = np.random.SeedSequence([23, 1, int(spec.seed)]).spawn(3)
    rng = np.random.default_rng(layout_ss)
    found = None
    for _ in range(60):
        plan = pl.build_plan(rng)
        if spec.kind == "room":
            route = rt.plan_route(plan, rng)
            timeline = None if route is None else route.forward
        else:
            timeline = _corridor_route(plan, rng, spec)
        if timeline is not None:
            found = (plan, timeline)
            break
    if found is None:
        raise RuntimeError("indoor seed %d: no route fits" % spec.seed)
    plan, timeline = found
    n = min(spec.frames, int(math.floor(timeline.duration * spec.fps + 1e-9)) + 1)
    positions, yaws = timeline.at(np.arange(n) / spec.fps)
    crng = np.random.default_rng(camera_ss)
    height = float(crng.uniform(0.5, 1.2))
    t = np.arange(n) / spec.fps
    a1, T1, ph = crng.uniform(0.03, 0.08), crng.uniform(6.0, 14.0), crng.uniform(0, 2 * math.pi)
    dim = spec.light == "dim"
    exposure = (0.55 if dim else 1.0) * (1.0 + a1 * np.sin(2 * math.pi * t / T1 + ph))
    noise_sigma = float(crng.uniform(1.5, 3.0)) * (2.0 if dim else 1.0)
    noise_seed = int(crng.integers(0, 2 ** 31))
    atlas, light = rd.build_atlas(plan, np.random.default_rng(texture_ss))
    scene = rd.Scene(plan, atlas, scenario_camera(), height, spec.fps, positions, yaws, [], [],
                     {}, {}, light, exposure, noise_seed, noise_sigma)
    p0, y0 = positions[0], float(yaws[0])
    c0, s0 = math.cos(y0), math.sin(y0)
    poses = np.zeros((n, 4, 4))
    for k in range(n):
        d = positions[k] - p0
        x, z = c0 * d[0] - s0 * d[1], s0 * d[0] + c0 * d[1]
        a = float(yaws[k]) - y0
        c, s = math.cos(a), math.sin(a)
        poses[k] = [[c, 0, s, x], [0, 1, 0, 0.0], [-s, 0, c, z], [0, 0, 0, 1]]
    return Indoor(scene, poses, positions, yaws, height)


def frame(indoor: Indoor, k: int) -> np.ndarray:
    img, _ = indoor.scene.render(k)
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
