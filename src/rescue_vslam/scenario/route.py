"""The camera's walk through a plan: from a start room A through the corridor into room B,
where it looks away from what it came to see and back. Walking legs follow a polyline with
rounded corners (arcs) at a speed that changes from leg to leg and slows in the turns; some
turns are made on the spot. The timeline is sampled finely and read at the frame times.

The route can go on past its natural end (back to room A, then forward again, ...) so any
number of frames can be asked for; the frames of the natural route never change with it."""

import math
from typing import List, NamedTuple, Tuple

import numpy as np

from rescue_vslam.scenario.plan import Plan, corridor_polygon, direction, heading

DT = 0.01                 # timeline resolution, seconds
MAX_YAW_RATE = math.radians(45.0)
ACCEL = 0.6               # m/s^2


class Timeline(NamedTuple):
    t: np.ndarray         # (n,) seconds, increasing
    xy: np.ndarray        # (n, 2) plan position
    yaw: np.ndarray       # (n,) unwrapped heading

    def at(self, times: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        times = np.asarray(times, float)
        x = np.interp(times, self.t, self.xy[:, 0])
        z = np.interp(times, self.t, self.xy[:, 1])
        return np.stack([x, z], axis=1), np.interp(times, self.t, self.yaw)

    @property
    def duration(self) -> float:
        return float(self.t[-1])


class Route(NamedTuple):
    forward: Timeline     # the natural route, from t = 0
    look_away: Tuple[float, float, float]  # times: arrival at the look-around spot, turned away, back
    waypoints: np.ndarray  # the walking polyline of the forward route
    spot: np.ndarray      # where the camera looks around in room B
    arrival_yaw: float


def fillet(points: np.ndarray, radii: List[float]) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points every centimetre along ``points`` with corners rounded by arcs of the
    given radius at each interior vertex (0 = a sharp corner), their headings and curvature."""
    pts = np.asarray(points, float)
    ds = 0.01
    out_p, out_h, out_k = [], [], []
    cur = pts[0]
    for i in range(1, len(pts)):
        a, b = pts[i - 1], pts[i]
        d_ab = (b - a) / np.linalg.norm(b - a)
        # where the straight part ends: before the next corner's arc
        end = b
        arc = None
        if i < len(pts) - 1 and radii[i] > 0:
            c = pts[i + 1]
            d_bc = (c - b) / np.linalg.norm(c - b)
            turn = math.atan2(d_ab[0] * d_bc[1] - d_ab[1] * d_bc[0], float(np.dot(d_ab, d_bc)))
            if abs(turn) > 1e-3:
                tl = radii[i] * math.tan(abs(turn) / 2.0)
                tl = min(tl, 0.45 * np.linalg.norm(b - a), 0.45 * np.linalg.norm(c - b))
                r = tl / math.tan(abs(turn) / 2.0)
                end = b - d_ab * tl
                arc = (end, d_ab, turn, r)
        seg = end - cur
        length = float(np.linalg.norm(seg))
        if length > 1e-9:
            n = max(1, int(math.ceil(length / ds)))
            s = np.arange(n) / float(n)
            out_p.append(cur[None, :] + seg[None, :] * s[:, None])
            out_h.append(np.full(n, heading(seg)))
            out_k.append(np.zeros(n))
        cur = end
        if arc is not None:
            start, d0, turn, r = arc
            # yaw grows clockwise seen from above in this convention: heading(d) = atan2(x, z)
            h0 = heading(d0)
            length = r * abs(turn)
            n = max(1, int(math.ceil(length / ds)))
            s = np.arange(n) / float(n)
            hs = h0 - turn * s      # turn > 0 is counter-clockwise in (x, z): heading decreases
            # the arc exactly: its centre is to the side of the turn
            sgn = 1.0 if turn > 0 else -1.0
            nrm = np.array([-d0[1], d0[0]]) * sgn
            centre = start + nrm * r
            ang0 = math.atan2(start[1] - centre[1], start[0] - centre[0])
            angs = ang0 + sgn * s * abs(turn)
            ps = np.stack([centre[0] + r * np.cos(angs), centre[1] + r * np.sin(angs)], axis=1)
            out_p.append(ps)
            out_h.append(hs)
            out_k.append(np.full(n, 1.0 / r))
            cur = np.array([centre[0] + r * math.cos(ang0 + sgn * abs(turn)),
                            centre[1] + r * math.sin(ang0 + sgn * abs(turn))])
    out_p.append(cur[None, :])
    out_h.append(np.array([out_h[-1][-1]]))
    out_k.append(np.zeros(1))
    return np.concatenate(out_p), np.concatenate(out_h), np.concatenate(out_k)


def corridor_side(pts: np.ndarray, width: float) -> np.ndarray:
    """The polyline ``width / 2`` to the left of ``pts`` (to the right for width < 0), with
    mitred corners."""
    poly = corridor_polygon(pts, abs(width))
    n = len(pts)
    return poly[:n] if width > 0 else poly[n:][::-1]


def _unwrap_to(yaws: np.ndarray, ref: float) -> np.ndarray:
    y = np.unwrap(yaws)
    return y + 2 * math.pi * round((ref - y[0]) / (2 * math.pi))


class _Builder:
    def __init__(self, start: np.ndarray, yaw: float):
        self.t = [0.0]
        self.xy = [np.asarray(start, float)]
        self.yaw = [float(yaw)]

    @property
    def now(self) -> float:
        return self.t[-1]

    def pause(self, seconds: float) -> None:
        n = max(1, int(round(seconds / DT)))
        for _ in range(n):
            self.t.append(self.t[-1] + DT)
            self.xy.append(self.xy[-1])
            self.yaw.append(self.yaw[-1])

    def turn(self, delta: float, rate: float) -> None:
        """On the spot, easing in and out, ``rate`` = the mean yaw rate."""
        seconds = max(0.5, abs(delta) / rate)
        n = max(2, int(round(seconds / DT)))
        y0 = self.yaw[-1]
        for k in range(1, n + 1):
            s = k / float(n)
            self.t.append(self.t[-1] + DT)
            self.xy.append(self.xy[-1])
            self.yaw.append(y0 + delta * (1 - math.cos(math.pi * s)) / 2.0)

    def turn_to(self, target_yaw: float, rate: float) -> None:
        delta = (target_yaw - self.yaw[-1] + math.pi) % (2 * math.pi) - math.pi
        self.turn(delta, rate)

    def walk(self, points: np.ndarray, radii: List[float], speeds: List[float]) -> None:
        """Along ``points`` (starting where the camera is), leg i at ``speeds[i]``."""
        p, h, k = fillet(points, radii)
        # which leg each sample is on: nearest polyline segment by arc position
        seg_len = np.linalg.norm(np.diff(points, axis=0), axis=1)
        cum = np.concatenate([[0], np.cumsum(seg_len)])
        step = np.linalg.norm(np.diff(p, axis=0), axis=1)
        s = np.concatenate([[0], np.cumsum(step)])
        s_scaled = s * (cum[-1] / max(s[-1], 1e-9))
        leg = np.clip(np.searchsorted(cum, s_scaled, side="right") - 1, 0, len(speeds) - 1)
        vmax = np.asarray(speeds, float)[leg]
        with np.errstate(divide="ignore"):
            vmax = np.minimum(vmax, np.where(k > 0, MAX_YAW_RATE / np.maximum(k, 1e-9), np.inf))
        # accelerate from rest and stop at the end, ACCEL-limited both ways
        v = vmax.copy()
        v[0] = 0.0
        for i in range(1, len(v)):
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * ACCEL * step[i - 1]))
        v[-1] = 0.0
        for i in range(len(v) - 2, -1, -1):
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * ACCEL * step[i]))
        v_mid = np.maximum((v[:-1] + v[1:]) / 2.0, 0.03)
        times = np.concatenate([[0], np.cumsum(step / v_mid)])
        yaw = _unwrap_to(h, self.yaw[-1])
        # heading must already point along the first leg: turn there first if it doesn't
        t0 = self.t[-1]
        grid = np.arange(DT, times[-1] + DT / 2, DT)
        xs = np.interp(grid, times, p[:, 0])
        zs = np.interp(grid, times, p[:, 1])
        ys = np.interp(grid, times, yaw)
        for tt, x, z, y in zip(grid, xs, zs, ys):
            self.t.append(t0 + float(tt))
            self.xy.append(np.array([x, z]))
            self.yaw.append(float(y))

    def timeline(self) -> Timeline:
        return Timeline(np.array(self.t), np.array(self.xy), np.array(self.yaw))


def _free_point(plan: Plan, rng: np.random.Generator, rect: np.ndarray, clearance: float,
                tries: int = 200):
    u = rect[1] - rect[0]
    v = rect[3] - rect[0]
    for _ in range(tries):
        p = rect[0] + u * rng.uniform(0.1, 0.9) + v * rng.uniform(0.1, 0.9)
        if plan.clearance_at(p)[0] >= clearance:
            return p
    return None


def plan_route(plan: Plan, rng: np.random.Generator):
    """The forward route, or None if this plan can't hold one (the caller draws another)."""
    room_a, room_b = plan.rooms[0], plan.rooms[1]
    g = 0.2
    w = plan.corridor_width
    d_in_a = room_a.door_centre + room_a.door_normal * (g / 2 + 0.9)
    # in the corridor the camera keeps to the right of the centre line by ``keep`` metres
    keep = float(rng.uniform(0.2, 0.4))
    right_line = corridor_side(plan.corridor, -2 * keep)
    seg_dirs = np.diff(plan.corridor, axis=0)
    seg_dirs /= np.linalg.norm(seg_dirs, axis=1, keepdims=True)
    rights = np.array([[d[1], -d[0]] for d in seg_dirs])
    d_out_a = room_a.door_centre - room_a.door_normal * (g / 2 + w / 2) + rights[room_a.segment] * keep
    d_out_b = room_b.door_centre - room_b.door_normal * (g / 2 + w / 2) + rights[room_b.segment] * keep
    d_in_b = room_b.door_centre + room_b.door_normal * (g / 2 + 1.0)
    spot = d_in_b + room_b.door_normal * rng.uniform(0.0, 0.6) + room_b.along * rng.uniform(-0.5, 0.5)
    if plan.clearance_at(spot)[0] < 1.0:
        spot = d_in_b + room_b.door_normal * 0.6
    s1 = None
    for _ in range(50):
        cand = _free_point(plan, rng, room_a.corners, 1.0)
        if cand is not None and np.linalg.norm(cand - d_in_a) > 1.8:
            s1 = cand
            break
    if s1 is None:
        return None
    to_door = heading(d_in_a - s1)
    first_turn = float(rng.choice([-1.0, 1.0]) * math.radians(rng.uniform(50.0, 120.0)))
    yaw0 = to_door - first_turn
    s0 = s1 - direction(yaw0) * rng.uniform(1.2, 1.8)
    if plan.clearance_at(s0)[0] < 0.5 or not plan.line_of_sight(s0, s1)[0]:
        return None
    # the walking polyline from s1 on; corridor joints between room A's segment and B's
    joints = [right_line[i] for i in range(room_a.segment + 1, room_b.segment + 1)]
    if room_a.segment == room_b.segment:
        return None
    points = [s1, d_in_a, d_out_a] + joints + [d_out_b, d_in_b, spot]
    radii = [0.0, 0.45, 0.7] + [float(rng.uniform(0.9, 1.4)) for _ in joints] + [0.7, 0.45, 0.0]
    # one corridor corner is taken on the spot: stop, turn, go on
    spin = int(rng.integers(0, len(joints))) if joints and rng.random() < 0.6 else -1
    speeds = [float(rng.uniform(0.7, 1.2)) for _ in range(len(points) - 1)]
    b = _Builder(s0, yaw0)
    b.walk(np.array([s0, s1]), [0.0, 0.0], [float(rng.uniform(0.4, 0.7))])
    b.pause(float(rng.uniform(0.2, 0.6)))
    b.turn_to(heading(d_in_a - s1), math.radians(rng.uniform(30.0, 45.0)))
    legs = []   # split the polyline at the spin corner
    if spin >= 0:
        k = 3 + spin
        legs.append((points[:k + 1], radii[:k] + [0.0], speeds[:k]))
        legs.append((points[k:], [0.0] + radii[k + 1:], speeds[k:]))
    else:
        legs.append((points, radii, speeds))
    for i, (pts, rad, spd) in enumerate(legs):
        if i > 0:
            b.pause(float(rng.uniform(0.2, 0.8)))
            b.turn_to(heading(pts[1] - pts[0]), math.radians(rng.uniform(30.0, 45.0)))
        b.walk(np.array(pts), rad, spd)
    arrive = b.now
    arrival_yaw = b.yaw[-1]
    b.pause(float(rng.uniform(0.5, 1.0)))
    away = float(rng.choice([-1.0, 1.0]) * math.radians(rng.uniform(95.0, 120.0)))
    rate = math.radians(rng.uniform(32.0, 42.0))
    b.turn(away, rate)
    turned = b.now
    b.pause(float(rng.uniform(0.6, 1.2)))
    turned_mid = (turned + b.now) / 2.0
    b.turn(-away, rate)
    back = b.now
    b.pause(float(rng.uniform(0.8, 1.5)))
    tl = b.timeline()
    # every sample of the walk keeps clear of the walls
    if np.min(plan.clearance_at(tl.xy)) < 0.3:
        return None
    return Route(tl, (arrive, turned_mid, back + 0.3), np.array(points), spot, arrival_yaw)


def extended(route: Route, duration: float) -> Timeline:
    """The route's timeline, continued past its end for ``duration`` seconds in all: back to
    where the first walk ended, then forward again, and so on (the first part unchanged)."""
    tl = route.forward
    if duration <= tl.duration:
        return tl
    parts_t, parts_xy, parts_yaw = [tl.t], [tl.xy], [tl.yaw]
    # the forward route from the end of the first walk on (after the first turn) and back
    pts = route.waypoints
    go_back = pts[::-1]
    now = tl.t[-1]
    forward = False
    while now < duration:
        here = parts_xy[-1][-1]
        yaw = parts_yaw[-1][-1]
        b = _Builder(here, yaw)
        poly = pts if forward else go_back
        b.turn_to(heading(poly[1] - poly[0]), math.radians(30.0))
        n = len(poly) - 1
        radii = [0.0] + [0.7] * (n - 1) + [0.0]
        b.walk(poly, radii, [0.75] * n)
        b.pause(1.0)
        t = np.array(b.t[1:]) + now
        parts_t.append(t)
        parts_xy.append(np.array(b.xy[1:]))
        parts_yaw.append(np.array(b.yaw[1:]))
        now = float(t[-1])
        forward = not forward
    return Timeline(np.concatenate(parts_t), np.concatenate(parts_xy), np.concatenate(parts_yaw))
