"""A seeded floor plan: a corridor that turns (45-120 degrees per turn) with rooms along it,
each joined to the corridor by a doorway through a wall of ``WALL_THICKNESS``.

Free space is drawn into a raster (``RES`` metres a cell); the walls are the boundary of the
free space, straight segments taken from its contours, so the plan is always closed and a
ray from any free point hits a wall. Plan coordinates are (x, z) in metres on the floor, with
the camera's yaw convention: heading ``yaw`` looks along ``(sin yaw, cos yaw)``."""

import math
from typing import Dict, List, NamedTuple, Optional, Tuple

import cv2
import numpy as np

RES = 0.02             # metres per raster cell
WALL_THICKNESS = 0.2   # between a room and the corridor (and between rooms)
SHIFT = 4              # sub-cell precision of the raster drawing (cv2 fixed point)


def direction(yaw: float) -> np.ndarray:
    """The unit floor vector a camera with heading ``yaw`` looks along."""
    return np.array([math.sin(yaw), math.cos(yaw)])


def heading(vec) -> float:
    return math.atan2(float(vec[0]), float(vec[1]))


def left_of(d: np.ndarray) -> np.ndarray:
    """The unit vector to the left of floor direction ``d`` (seen from above, camera's view)."""
    return np.array([-d[1], d[0]])


class Room(NamedTuple):
    corners: np.ndarray       # (4, 2) rectangle
    door_centre: np.ndarray   # (2,) in the middle of the doorway, halfway through the wall
    door_normal: np.ndarray   # (2,) unit, from the corridor into the room
    door_width: float
    segment: int              # the corridor segment it opens on
    along: np.ndarray         # unit vector along the corridor segment


class Plan(NamedTuple):
    corridor: np.ndarray      # (n + 1, 2) centre line
    corridor_width: float
    rooms: List[Room]
    walls: np.ndarray         # (N, 2, 2) segments a -> b (free side: a -> b runs left to right)
    wall_normal: np.ndarray   # (N, 2) unit, into the free side
    wall_region: np.ndarray   # (N,) region label of the free side
    labels: np.ndarray        # raster int16: 0 solid, 1 corridor, 2 + i room i
    origin: np.ndarray        # (2,) plan coordinates of the raster's corner (cell (0, 0)'s edge)
    clearance: np.ndarray     # raster float32: metres from the cell centre to the nearest solid
    lamps: Dict[int, np.ndarray]  # region label -> (k, 2) ceiling lamp positions
    ceiling_height: float
    cache: dict               # derived data kept with the plan (free cells per region, ...)

    def cell(self, pts) -> Tuple[np.ndarray, np.ndarray]:
        """Raster (row, col) of plan points, clipped to the raster."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        col = np.floor((p[:, 0] - self.origin[0]) / RES).astype(int)
        row = np.floor((p[:, 1] - self.origin[1]) / RES).astype(int)
        h, w = self.labels.shape
        return np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)

    def clearance_at(self, pts) -> np.ndarray:
        r, c = self.cell(pts)
        return self.clearance[r, c]

    def region_at(self, pts) -> np.ndarray:
        r, c = self.cell(pts)
        return self.labels[r, c]

    def line_of_sight(self, a: np.ndarray, b: np.ndarray, step: float = 0.04) -> np.ndarray:
        """For pairs of points (rows of ``a`` and ``b``), True where the straight line between
        them stays in free space."""
        a = np.asarray(a, float).reshape(-1, 2)
        b = np.asarray(b, float).reshape(-1, 2)
        if len(a) == 0:
            return np.zeros(0, bool)
        n = max(2, int(np.ceil(np.max(np.linalg.norm(b - a, axis=1)) / step)) + 1)
        t = np.linspace(0.0, 1.0, n)
        pts = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]
        free = self.region_at(pts.reshape(-1, 2)).reshape(len(a), n) > 0
        return free.all(axis=1)


def _fill(mask: np.ndarray, poly: np.ndarray, origin: np.ndarray, value: int) -> None:
    pts = np.round((np.asarray(poly) - origin) / RES * (1 << SHIFT)).astype(np.int32)
    cv2.fillPoly(mask, [pts.reshape(-1, 1, 2)], int(value), lineType=cv2.LINE_8, shift=SHIFT)


def corridor_polygon(pts: np.ndarray, width: float) -> np.ndarray:
    """The outline of a corridor of ``width`` along the polyline ``pts`` with mitred turns."""
    pts = np.asarray(pts, float)
    d = np.diff(pts, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lefts = np.array([left_of(v) for v in d])
    half = width / 2.0
    left, right = [pts[0] + half * lefts[0]], [pts[0] - half * lefts[0]]
    for i in range(1, len(pts) - 1):
        m = lefts[i - 1] + lefts[i]
        m /= np.linalg.norm(m)
        k = half / float(np.dot(m, lefts[i]))
        left.append(pts[i] + k * m)
        right.append(pts[i] - k * m)
    left.append(pts[-1] + half * lefts[-1])
    right.append(pts[-1] - half * lefts[-1])
    return np.array(left + right[::-1])


def _rect(base: np.ndarray, u: np.ndarray, n: np.ndarray, length: float, depth: float) -> np.ndarray:
    return np.array([base, base + u * length, base + u * length + n * depth, base + n * depth])


def _walls_from_mask(free: np.ndarray, labels: np.ndarray, origin: np.ndarray):
    """Straight wall segments around the free space, each oriented for its free side."""
    contours, _ = cv2.findContours(free, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    segs = []
    for cnt in contours:
        if len(cnt) < 4:
            continue
        poly = cv2.approxPolyDP(cnt, 0.9, True).reshape(-1, 2).astype(float)
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            if np.linalg.norm(b - a) < 1.0:
                continue
            segs.append((a, b))
    walls, normals, regions = [], [], []
    h, w = free.shape
    for a, b in segs:
        # contour points are centres of the free cells along the boundary; the walls run
        # through them (moving each segment out by half a cell would open gaps at corners)
        pa = origin + (a + 0.5) * RES
        pb = origin + (b + 0.5) * RES
        d = (pb - pa) / np.linalg.norm(pb - pa)
        n = left_of(d)
        mid = (pa + pb) / 2.0
        side = 0
        for sgn in (1.0, -1.0):
            probe = mid + sgn * n * 2.5 * RES
            c = int(np.floor((probe[0] - origin[0]) / RES))
            r = int(np.floor((probe[1] - origin[1]) / RES))
            if 0 <= r < h and 0 <= c < w and free[r, c]:
                side += sgn
        if side == 0:     # never seen; keep it all the same: a missing wall is a hole
            side = 1.0
        n = n * side
        # seen from the free side (looking along -n), a -> b runs left to right
        right = np.array([-n[1], n[0]])
        if np.dot(pb - pa, right) < 0:
            pa, pb = pb, pa
        probe = mid + n * 3.5 * RES
        c = int(np.clip(np.floor((probe[0] - origin[0]) / RES), 0, w - 1))
        r = int(np.clip(np.floor((probe[1] - origin[1]) / RES), 0, h - 1))
        walls.append((pa, pb))
        normals.append(n)
        regions.append(int(labels[r, c]))
    return np.array(walls), np.array(normals), np.array(regions, dtype=int)


def build_plan(rng: np.random.Generator, attempts: int = 40) -> Plan:
    """A corridor of 2-3 segments with a start room A on its first segment, a goal room B on
    its last, and up to two more rooms. Raises RuntimeError if no layout fits (never seen)."""
    for _ in range(attempts):
        plan = _try_plan(rng)
        if plan is not None:
            return plan
    raise RuntimeError("no floor plan fits")


def _try_plan(rng: np.random.Generator) -> Optional[Plan]:
    width = float(rng.uniform(2.4, 3.0))
    ceiling = float(rng.uniform(2.5, 2.9))
    nseg = 2 if rng.random() < 0.6 else 3
    pts = [np.zeros(2)]
    yaw = 0.0
    lengths = []
    for i in range(nseg):
        if i > 0:
            yaw += float(rng.choice([-1.0, 1.0]) * math.radians(rng.uniform(45.0, 120.0)))
        length = float(rng.uniform(5.0, 7.5))
        lengths.append(length)
        pts.append(pts[-1] + length * direction(yaw))
    pts = np.array(pts)
    corridor = corridor_polygon(pts, width)
    rooms_geo = []   # (room rect, door rect, Room)
    span_lo = pts.min(axis=0) - 9.0
    span_hi = pts.max(axis=0) + 9.0
    origin = np.floor(span_lo)
    shape = (int(np.ceil((span_hi[1] - origin[1]) / RES)), int(np.ceil((span_hi[0] - origin[0]) / RES)))
    free = np.zeros(shape, np.uint8)
    _fill(free, corridor, origin, 1)
    g = WALL_THICKNESS
    guard = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(0.75 * g / RES) + 1,) * 2)

    def try_room(seg: int, lo: float, hi: float, min_depth: float) -> Optional[Room]:
        p0, p1 = pts[seg], pts[seg + 1]
        u = (p1 - p0) / np.linalg.norm(p1 - p0)
        seg_len = float(np.linalg.norm(p1 - p0))
        for _ in range(12):
            side = float(rng.choice([-1.0, 1.0]))
            n = side * left_of(u)
            door_w = float(rng.uniform(1.0, 1.35))
            room_w = float(rng.uniform(4.5, 7.0))
            depth = float(rng.uniform(max(4.5, min_depth), max(6.5, min_depth + 0.5)))
            t_door = float(rng.uniform(lo, hi)) * seg_len
            # the doorway stays on the straight part of the corridor wall
            margin0 = 0.4 if seg == 0 else width + 0.4
            margin1 = 0.4 if seg == nseg - 1 else width + 0.4
            if t_door - door_w / 2 < margin0 or t_door + door_w / 2 > seg_len - margin1:
                continue
            a = float(rng.uniform(-room_w / 2 + 0.5 + door_w / 2, room_w / 2 - 0.5 - door_w / 2))
            base = p0 + u * (t_door - a - room_w / 2) + n * (width / 2 + g)
            rect = _rect(base, u, n, room_w, depth)
            test = np.zeros(shape, np.uint8)
            _fill(test, rect, origin, 1)
            if np.any(test & cv2.dilate(free, guard)):
                continue
            centre = p0 + u * t_door + n * (width / 2 + g / 2)
            door = _rect(centre - u * door_w / 2 - n * (g / 2 + 0.06), u, n, door_w, g + 0.12)
            room = Room(rect, centre, n, door_w, seg, u)
            rooms_geo.append((rect, door, room))
            free[test > 0] = 1
            return room
        return None

    room_a = try_room(0, 0.12, 0.35, 4.5)
    room_b = try_room(nseg - 1, 0.55, 0.85, 5.5)
    if room_a is None or room_b is None:
        return None
    for _ in range(int(rng.integers(1, 3))):
        seg = int(rng.integers(0, nseg))
        try_room(seg, 0.1, 0.9, 4.0)
    labels = np.zeros(shape, np.int16)
    _fill(labels, corridor, origin, 1)
    for i, (rect, door, _) in enumerate(rooms_geo):
        _fill(labels, rect, origin, 2 + i)
        _fill(labels, door, origin, 2 + i)
    # a doorway only joins what it touches: keep the corridor where the door rect overlapped it
    _fill(labels, corridor, origin, 1)
    free = (labels > 0).astype(np.uint8)
    walls, normals, regions = _walls_from_mask(free, labels, origin)
    clearance = cv2.distanceTransform(free, cv2.DIST_L2, 5).astype(np.float32) * RES
    lamps = {1: _corridor_lamps(pts, rng)}
    for i, (rect, _, _) in enumerate(rooms_geo):
        lamps[2 + i] = _room_lamps(rect, rng)
    rooms = [r for _, _, r in rooms_geo]
    return Plan(pts, width, rooms, walls, normals, regions, labels, origin.astype(float),
                clearance, lamps, ceiling, {})


def _corridor_lamps(pts: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    out = []
    spacing = float(rng.uniform(2.8, 4.0))
    for p0, p1 in zip(pts[:-1], pts[1:]):
        length = float(np.linalg.norm(p1 - p0))
        k = max(1, int(length / spacing))
        for j in range(k):
            out.append(p0 + (p1 - p0) * (j + 0.5) / k)
    return np.array(out)


def _room_lamps(rect: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    centre = rect.mean(axis=0)
    u = rect[1] - rect[0]
    v = rect[3] - rect[0]
    axis = u if np.linalg.norm(u) >= np.linalg.norm(v) else v
    if rng.random() < 0.5:
        return np.array([centre])
    return np.array([centre - axis / 6.0, centre + axis / 6.0])
