#!/usr/bin/env python3
"""Loop closure on against off on generated sequences that revisit places (issue 23, 5): a
loop closure must never make the map worse, and must still close where there is drift.

    ./rescue env python -m bench.loop_sets --out out/loops.json [--seeds 0 1 2] [--kinds ...]

Kinds (each a textured box world, 640x480, f = 500 px, rendered by ray casting with exact
ground truth, 10 fps; the seed draws the textures and a small wobble of the path):

- ``corridor``: an L-shaped corridor: down the first leg, round the bend, down the second leg
  towards its end wall (seen from the bend 9 m away, later from 2 m), round at the end and
  back to the bend: the far wall seen from afar and near (the issue's 3.41 m case);
- ``ring``: once round a square corridor ring and on past the start (a real loop after drift);
- ``opposite``: down a corridor and back the same way, facing the other way, past the start;
- ``distance``: a room circled looking outwards at 2.4 m from its centre, then at 0.9 m.

Each sequence runs with ``loop_closure`` on and off (threaded: false, deterministic); the
JSON gets per run the ATE (Sim(3)-aligned), the pose ratio and the loop closer's counts."""

import argparse
import json
import os
import sys
import time
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from bench.planeworld import Plane, make_texture
from bench import planeworld

W, H = 640, 480
F = 500.0
CX, CY = (W - 1) / 2.0, (H - 1) / 2.0
KINDS = ("corridor", "ring", "opposite", "distance")
TURN_PER_FRAME = np.radians(3.0)


def _wall(a, b, rng, y0=-1.2, y1=1.2, ppm=120.0) -> Plane:
    """A vertical wall from plan point a to b (x, z), floor y1 to ceiling y0 (y down)."""
    a3 = np.array([a[0], y0, a[1]], float)
    d = np.array([b[0] - a[0], 0.0, b[1] - a[1]], float)
    length = float(np.linalg.norm(d))
    size = (length, y1 - y0)
    return Plane(a3, d / length, np.array([0.0, 1.0, 0.0]), size,
                 make_texture(int(size[0] * ppm), int(size[1] * ppm), rng), ppm)


def _slab(x0, z0, x1, z1, y, rng, ppm=80.0) -> Plane:
    size = (x1 - x0, z1 - z0)
    return Plane(np.array([x0, y, z0], float), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]),
                 size, make_texture(int(size[0] * ppm), int(size[1] * ppm), rng), ppm)


def render(planes: List[Plane], T_wc: np.ndarray, noise: float, rng) -> np.ndarray:
    return planeworld.render(planes, T_wc, (W, H), (F, F, CX, CY), noise, rng)


def _pose(x: float, z: float, yaw: float) -> np.ndarray:
    """Camera-to-world at plan (x, z), eye height 0 (y down), looking along yaw (0 = +z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [x, 0.0, z]
    return T


def _polyline_path(points, step: float, turn_radius: float) -> List[Tuple[float, float, float]]:
    """(x, z, yaw) every ``step`` metres along a polyline whose corners are rounded by arcs
    of ``turn_radius`` (a walk that turns as it goes, never on the spot). A corner that turns
    back (180 deg) is a U-turn: a half circle of that radius."""
    radii = [p[2] if len(p) > 2 else turn_radius for p in points]  # a corner's own radius
    pts = [np.asarray(p[:2], float) for p in points]
    samples = []
    # densify: straight segments and corner arcs as a list of (x, z)
    dense = [pts[0]]
    for i in range(1, len(pts) - 1):
        a, b, c = pts[i - 1], pts[i], pts[i + 1]
        turn_radius = radii[i]
        d1 = (b - a) / np.linalg.norm(b - a)
        d2 = (c - b) / np.linalg.norm(c - b)
        cosang = float(np.clip(d1 @ d2, -1, 1))
        ang = np.arccos(cosang)
        if ang < 1e-6:
            dense.append(b)
            continue
        if ang > np.pi - 1e-3:  # U-turn: half circle to the left of d1
            left = np.array([-d1[1], d1[0]]) * -1.0
            centre = b + left * turn_radius - d1 * turn_radius
            start = b - d1 * turn_radius
            for k in range(0, 33):
                th = np.pi * k / 32.0
                r0 = start - centre
                rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
                dense.append(centre + rot @ r0)
            continue
        back = turn_radius * np.tan(ang / 2.0)
        p_in, p_out = b - d1 * back, b + d2 * back
        for k in range(0, 17):
            s = k / 16.0
            q = (1 - s) ** 2 * p_in + 2 * (1 - s) * s * b + s ** 2 * p_out
            dense.append(q)
    dense.append(pts[-1])
    dense = np.array(dense)
    d = np.diff(dense, axis=0)
    seg = np.linalg.norm(d, axis=1)
    keep = seg > 1e-9
    dense = np.concatenate([dense[:1], dense[1:][keep]])
    d, seg = d[keep], seg[keep]
    heading = np.unwrap(np.arctan2(d[:, 0], d[:, 1]))
    # a frame moves ``step`` metres or turns TURN_PER_FRAME, whichever comes first (slower in
    # the turns, as a walker is)
    turn = np.abs(np.diff(np.concatenate([heading[:1], heading])))
    cost = np.maximum(seg / step, turn / TURN_PER_FRAME)
    cum = np.concatenate([[0.0], np.cumsum(cost)])
    out = []
    for c in np.arange(0.0, cum[-1], 1.0):
        j = int(np.clip(np.searchsorted(cum, c, side="right") - 1, 0, len(seg) - 1))
        f = (c - cum[j]) / max(cost[j], 1e-12)
        p = dense[j] + f * (dense[j + 1] - dense[j])
        out.append((float(p[0]), float(p[1]), float(heading[j])))
    # smooth the heading a little (no kinks at the arcs' joints)
    yaw = np.array([o[2] for o in out])
    k = 3
    yaw_s = np.convolve(np.pad(yaw, k, mode="edge"), np.ones(2 * k + 1) / (2 * k + 1), "valid")
    return [(x, z, float(y)) for (x, z, _), y in zip(out, yaw_s)]


class World(NamedTuple):
    planes: List[Plane]
    poses: np.ndarray


def build(kind: str, seed: int) -> World:
    rng = np.random.default_rng([seed, KINDS.index(kind)])
    tex = np.random.default_rng([seed, 100 + KINDS.index(kind)])
    wob = rng.uniform(0.0, 0.12)
    if kind == "corridor":
        # first leg along +z (x in [-1.3, 1.3], z from -1 to 6.6), second leg along +x
        # (z in [4, 6.6], x from 1.3 to 10); its end wall at x = 10 is seen from the bend
        # about 9 m away and later from 1.5 m
        walls = [((-1.3, -1), (1.3, -1)), ((-1.3, -1), (-1.3, 6.6)), ((-1.3, 6.6), (10, 6.6)),
                 ((10, 6.6), (10, 4)), ((10, 4), (1.3, 4)), ((1.3, 4), (1.3, -1))]
        route = [(0, 0), (0, 5.3), (8.6, 5.3, 0.4), (8.6, 4.5, 0.4), (2.0, 4.5)]
        step, radius = 0.08, 0.9
    elif kind == "ring":
        # a square ring corridor around a block: outer [-1.2, 7.2]^2, inner [1.2, 4.8]^2
        walls = [((-1.2, -1.2), (7.2, -1.2)), ((7.2, -1.2), (7.2, 7.2)), ((7.2, 7.2), (-1.2, 7.2)),
                 ((-1.2, 7.2), (-1.2, -1.2)), ((1.2, 1.2), (4.8, 1.2)), ((4.8, 1.2), (4.8, 4.8)),
                 ((4.8, 4.8), (1.2, 4.8)), ((1.2, 4.8), (1.2, 1.2))]
        route = [(0, 0), (0, 6), (6, 6), (6, 0), (0, 0), (0, 3.0)]
        step, radius = 0.1, 0.8
    elif kind == "opposite":
        walls = [((-1.3, -2), (1.3, -2)), ((-1.3, -2), (-1.3, 10)), ((-1.3, 10), (1.3, 10)),
                 ((1.3, 10), (1.3, -2))]
        route = [(-0.4, 0), (-0.4, 7.5), (0.4, 7.5), (0.4, -1.0)]
        step, radius = 0.08, 0.4
    elif kind == "distance":
        walls = [((-4, -4), (4, -4)), ((4, -4), (4, 4)), ((4, 4), (-4, 4)), ((-4, 4), (-4, -4))]
        route = None
        step, radius = 0.0, 0.0
    else:
        raise ValueError("unknown kind %r" % kind)
    planes = [_wall(a, b, tex) for a, b in walls]
    xs = [p[0] for w in walls for p in w]
    zs = [p[1] for w in walls for p in w]
    planes.append(_slab(min(xs), min(zs), max(xs), max(zs), 1.2, tex))   # floor
    planes.append(_slab(min(xs), min(zs), max(xs), max(zs), -1.2, tex))  # ceiling
    if route is not None:
        path = _polyline_path(route, step, radius)
    else:
        path = []
        # once round at 2.4 m, inwards over a quarter turn, once more round at 0.9 m
        for a in np.arange(0.0, 2 * np.pi * 2.2, np.radians(2.8)):
            f = np.clip((a - 2 * np.pi) / (0.5 * np.pi), 0.0, 1.0)
            r = 2.4 + (0.9 - 2.4) * f
            path.append((r * np.sin(a), r * np.cos(a), float(a)))
    ph = rng.uniform(0, 2 * np.pi)
    poses = []
    for i, (x, z, yaw) in enumerate(path):
        T = _pose(x + wob * np.sin(0.11 * i + ph), z, yaw + 0.5 * wob * np.sin(0.07 * i + ph))
        T[1, 3] = 0.05 * np.sin(0.2 * i)
        poses.append(T)
    poses = np.array(poses)
    return World(planes, poses)


def sequence(kind: str, seed: int) -> Tuple[List[np.ndarray], np.ndarray]:
    world = build(kind, seed)
    rng = np.random.default_rng(seed + 7)
    images = [render(world.planes, T, 2.0, rng) for T in world.poses]
    return images, world.poses


def camera():
    from rescue_vslam.slam import PinholeCamera
    return PinholeCamera(F, F, CX, CY, W, H)


def run_one(images, poses, overrides: dict) -> dict:
    from rescue_vslam.slam import SlamSystem, load_params
    from rescue_vslam.slam.evaluation import ate
    values = {"threaded": False}
    values.update(overrides)
    system = SlamSystem(camera(), load_params(overrides=values))
    t0 = time.perf_counter()
    try:
        for i, img in enumerate(images):
            system.process(img, i / 10.0)
        system.finish()
    finally:
        system.close()
    traj = system.trajectory()
    idx = [i for i, _, _ in traj]
    res = {"frames": len(images), "pose_ratio": len(idx) / float(len(images)),
           "seconds": time.perf_counter() - t0}
    if len(idx) >= 3:
        est = np.array([T[:3, 3] for _, _, T in traj])
        res["ate"] = float(ate(est, poses[idx, :3, 3]).rmse)
    else:
        res["ate"] = float("nan")
    st = system.status()
    res["loops"] = st.loop_closures
    res["loop_pairs"] = [list(p) for p in st.loop_pairs]
    lc = system.loop_closer
    if lc is not None:
        res["loop_stats"] = dict(getattr(lc, "stats", {}))
    return res


def run_folder(folder: str, overrides: dict, seed: int = 0) -> dict:
    """One ``./rescue slam`` run (threaded, as the CLI) over a KITTI-style or scenario folder."""
    from rescue_vslam.app.slam_mode import run_slam
    images = os.path.join(folder, "images")
    if not os.path.isdir(images):
        images = os.path.join(folder, "image_l")
    t0 = time.perf_counter()
    system = run_slam(images, os.path.join(folder, "calib.txt"), None,
                      gt=os.path.join(folder, "poses.txt"), overrides=overrides, seed=seed,
                      keep_system=True)
    lc = system["system"].loop_closer
    st = system["system"].status()
    return {"ate": float(system["ate"]), "pose_ratio": float(system["pose_ratio"]),
            "loops": st.loop_closures, "loop_pairs": [list(p) for p in st.loop_pairs],
            "loop_stats": dict(getattr(lc, "stats", {})) if lc is not None else {},
            "seconds": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=KINDS)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=YAML",
                    help="a SLAM parameter for both runs (YAML value)")
    ap.add_argument("--only-on", action="store_true", help="loop closure on only")
    ap.add_argument("--only-off", action="store_true", help="loop closure off only")
    ap.add_argument("--resume", action="store_true", help="skip the runs --out already has")
    ap.add_argument("--folder", action="append", default=[],
                    help="instead: ./rescue slam runs over this folder (KITTI or scenario)")
    ap.add_argument("--runs", type=int, default=1, help="with --folder: seeds 0..N-1 each")
    args = ap.parse_args(argv)
    import yaml
    extra = {}
    for kv in args.set:
        if "=" not in kv:
            sys.stderr.write("error: --set wants KEY=VALUE, got %r\n" % kv)
            return 2
        k, v = kv.split("=", 1)
        extra[k] = yaml.safe_load(v)
    results = {}
    if os.path.isfile(args.out):
        with open(args.out) as handle:
            results = json.load(handle)
    for folder in args.folder:
        for seed in range(args.runs):
            for lc in _switches(args):
                key = "%s/%d/%s" % (os.path.basename(os.path.normpath(folder)), seed,
                                    "on" if lc else "off")
                _record(args.out, results, key, 28,
                        run_folder(folder, dict(extra, loop_closure=lc), seed))
    if args.folder:
        return 0
    for seed in args.seeds:
        for kind in args.kinds:
            images, poses = sequence(kind, seed)
            for lc in _switches(args):
                if "%s/%d/%s" % (kind, seed, "on" if lc else "off") in results and args.resume:
                    continue
                key = "%s/%d/%s" % (kind, seed, "on" if lc else "off")
                _record(args.out, results, key, 20,
                        run_one(images, poses, dict(extra, loop_closure=lc)))
    return 0


def _record(out: str, results: dict, key: str, width: int, r: dict) -> None:
    """One run's result: kept under ``key``, a line on stdout, the JSON rewritten."""
    results[key] = r
    print("%-*s ate=%.4f pose=%.2f loops=%d %s %s (%.0f s)" % (
        width, key, r["ate"], r["pose_ratio"], r["loops"], r["loop_pairs"],
        r.get("loop_stats", ""), r["seconds"]), flush=True)
    _write(out, results)


def _switches(args) -> tuple:
    return (True,) if args.only_on else (False,) if args.only_off else (True, False)


def _write(path: str, results: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as handle:
        json.dump(results, handle, indent=1)
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
