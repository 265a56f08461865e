"""Where the people of a scenario stand and walk. Standing people are placed where the camera
sees them whole from several places along its walk (one of them in room B, ahead of the spot
where the camera looks away and back, so it is seen, lost and seen again); walkers go back
and forth along a straight path at 0.5-1.4 m/s, never closer than ``WALKER_DISTANCE`` to the
camera. Visibility here is the plan's: in the field of view, whole in the image, and no wall
on the line of sight (the renderer's ground truth is exact; this only chooses places)."""

import math
from typing import List, NamedTuple, Optional

import numpy as np

from rescue_vslam.scenario.plan import RES, Plan, direction

MIN_DISTANCE = 1.0        # metres between a standing person and the camera, always
WALKER_DISTANCE = 1.6     # the same for walkers
WALL_CLEARANCE = 0.55


class Person(NamedTuple):
    pid: int
    kind: str                 # "standing" or "walking"
    height: float             # metres
    path: np.ndarray          # (1, 2) for standing, (2, 2) for walking: plan coordinates
    speed: float              # m/s, 0 standing
    pause: float              # seconds at each end of the walk
    phase: float              # seconds into the walking cycle at t = 0
    track: int                # index of the video track the sprites come from

    def position(self, t) -> np.ndarray:
        """Foot point(s) on the floor at time(s) ``t`` (plan coordinates), shape (n, 2)."""
        t = np.atleast_1d(np.asarray(t, float))
        if self.kind != "walking":
            return np.repeat(self.path[:1], len(t), axis=0)
        a, b = self.path[0], self.path[-1]
        length = float(np.linalg.norm(b - a))
        leg = length / self.speed
        cycle = 2 * (leg + self.pause)
        tau = np.mod(t + self.phase, cycle)
        s = np.where(tau < leg, tau / leg,
             np.where(tau < leg + self.pause, 1.0,
             np.where(tau < 2 * leg + self.pause, 1.0 - (tau - leg - self.pause) / leg, 0.0)))
        return a[None, :] + (b - a)[None, :] * s[:, None]

    def velocity(self, t) -> np.ndarray:
        dt = 0.05
        return (self.position(np.asarray(t, float) + dt) - self.position(np.asarray(t, float) - dt)) / (2 * dt)


class Camera(NamedTuple):
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


def seen(plan: Plan, cam: Camera, h: float, cpos: np.ndarray, cyaw: np.ndarray,
         ppos: np.ndarray, pheight: float, margin: float = 4.0, max_range: float = 10.0,
         others: Optional[np.ndarray] = None) -> np.ndarray:
    """(n,) True where a person of ``pheight`` at ``ppos[i]`` is whole in the image of the
    camera at ``cpos[i]``, ``cyaw[i]`` (height ``h``) with nothing in between, and (given
    ``others``, standing people's positions (m, 2)) not overlapping any of them in the image."""
    cpos = np.asarray(cpos, float).reshape(-1, 2)
    ppos = np.asarray(ppos, float).reshape(-1, 2)
    f = np.stack([np.sin(cyaw), np.cos(cyaw)], axis=1)
    r = np.stack([f[:, 1], -f[:, 0]], axis=1)
    d = ppos - cpos
    z = np.sum(d * f, axis=1)
    x = np.sum(d * r, axis=1)
    ok = (z > 1.0) & (z < max_range)
    zc = np.maximum(z, 1e-6)
    half_w = 0.28
    ok &= (cam.fx * (x - half_w) / zc + cam.cx > margin)
    ok &= (cam.fx * (x + half_w) / zc + cam.cx < cam.width - 1 - margin)
    ok &= (cam.cy - cam.fy * (pheight - h) / zc > margin)
    ok &= (cam.cy + cam.fy * h / zc < cam.height - 1 - margin)
    idx = np.nonzero(ok)[0]
    if len(idx):
        side = r[idx] * half_w
        los = plan.line_of_sight(cpos[idx], ppos[idx])
        los &= plan.line_of_sight(cpos[idx], ppos[idx] + side)
        los &= plan.line_of_sight(cpos[idx], ppos[idx] - side)
        ok[idx] = los
    if others is not None and len(others):
        for q in np.asarray(others, float).reshape(-1, 2):
            dq = q[None, :] - cpos
            zq = np.sum(dq * f, axis=1)
            xq = np.sum(dq * r, axis=1)
            zqc = np.maximum(zq, 1e-6)
            apart = np.abs(xq / zqc - x / zc) > 0.7 * (half_w / zqc + half_w / zc)
            ok &= (zq < 0.3) | apart
    return ok


def places(cpos: np.ndarray, mask: np.ndarray, cell: float = 1.0) -> int:
    """How many distinct ``cell``-metre squares the camera saw from (where ``mask``)."""
    if not np.any(mask):
        return 0
    keys = np.floor(cpos[mask] / cell).astype(int)
    return len({(int(a), int(b)) for a, b in keys})


def _candidates(plan: Plan, rng: np.random.Generator, region: int, n: int) -> np.ndarray:
    """Up to ``n`` random points of ``region`` at least WALL_CLEARANCE from any wall."""
    key = ("free", region)
    if key not in plan.cache:
        plan.cache[key] = np.nonzero((plan.labels == region) & (plan.clearance >= WALL_CLEARANCE))
    rows, cols = plan.cache[key]
    if len(rows) == 0:
        return np.zeros((0, 2))
    pick = rng.choice(len(rows), size=min(n, len(rows)), replace=False)
    return plan.origin[None, :] + (np.stack([cols[pick], rows[pick]], axis=1) + 0.5) * RES


def place_people(plan: Plan, route, cam: Camera, h: float, rng: np.random.Generator,
                 frame_t: np.ndarray, all_t: np.ndarray, timeline_all, n_tracks: int,
                 walker_tracks: List[int]) -> Optional[List[Person]]:
    """Standing people and walkers for this plan and route, or None if the look-away person
    can't be placed (the caller draws another plan)."""
    cpos, cyaw = route.forward.at(frame_t)
    apos, _ = timeline_all.at(all_t)
    people = []   # type: List[Person]
    used_tracks = set()

    def pick_track(pool) -> int:
        free = [t for t in pool if t not in used_tracks]
        if not free:
            free = list(pool)
        t = int(free[int(rng.integers(0, min(len(free), 6)))])
        used_tracks.add(t)
        return t

    standing_pool = list(range(min(n_tracks, 18)))
    rng.shuffle(standing_pool)

    def far_from_everything(p: np.ndarray, extra: float = 0.0) -> bool:
        if np.min(np.linalg.norm(apos - p[None, :], axis=1)) < MIN_DISTANCE + extra:
            return False
        for q in people:
            if q.kind == "standing" and np.linalg.norm(q.path[0] - p) < 1.0:
                return False
            if q.kind == "walking":
                a, b = q.path[0], q.path[-1]
                s = np.clip(np.dot(p - a, b - a) / max(1e-9, np.dot(b - a, b - a)), 0, 1)
                if np.linalg.norm(a + s * (b - a) - p) < 0.8:
                    return False
        return True

    # 1. the one the camera looks away from in room B: ahead of the spot when it arrives
    arrive, away, back = route.look_away
    i_arr = int(np.searchsorted(frame_t, arrive))
    i_away = int(np.searchsorted(frame_t, away))
    i_back = min(len(frame_t) - 1, int(np.searchsorted(frame_t, back)) + 2)
    look = None
    region_b = 3    # plan.rooms[1]
    cands = _candidates(plan, rng, region_b, 400)
    heights = rng.uniform(1.5, 1.85, len(cands))
    idx = np.array([i_arr, i_away, i_back])
    valid = []
    for j, p in enumerate(cands):
        if not far_from_everything(p, 0.5):
            continue
        v = seen(plan, cam, h, cpos[idx], cyaw[idx], np.repeat(p[None], 3, 0), float(heights[j]))
        if v[0] and not v[1] and v[2]:
            valid.append(j)
    best_score = -1
    for j in valid[:60]:
        v = seen(plan, cam, h, cpos, cyaw, np.repeat(cands[j][None], len(cpos), 0), float(heights[j]))
        score = places(cpos, v, 0.5)
        if score > best_score:
            look, best_score = (cands[j], float(heights[j])), score
    if look is None:
        return None
    people.append(Person(0, "standing", look[1], look[0][None, :], 0.0, 0.0, 0.0,
                         pick_track(standing_pool)))

    # 2. more standing people: room A, the corridor (1-2), maybe another room or room B again
    wanted = [2, 1] + ([1] if rng.random() < 0.6 else []) + [int(rng.choice([3, 2]))]
    for region in wanted:
        if region >= 2 + len(plan.rooms):
            region = 2 + len(plan.rooms) - 1
        cands = _candidates(plan, rng, region, 160)
        best, best_score = None, 0
        for p in cands:
            height = float(rng.uniform(1.5, 1.85))
            if not far_from_everything(p, 0.3 if region != 1 else 0.05):
                continue
            v = seen(plan, cam, h, cpos, cyaw, np.repeat(p[None], len(cpos), 0), height,
                     others=np.array([q.path[0] for q in people]))
            score = places(cpos, v)
            if score > best_score:
                best, best_score = (p, height), score
        if best is not None and best_score >= 3:
            people.append(Person(len(people), "standing", best[1], best[0][None, :], 0.0, 0.0,
                                 0.0, pick_track(standing_pool)))

    # 3. walkers: straight paths anywhere free, checked against the camera at every moment
    n_walk = int(rng.integers(1, 3))
    regions = [1] + list(range(2, 2 + len(plan.rooms)))
    for _ in range(n_walk):
        best, best_score = None, 0
        for _ in range(160):
            region = int(rng.choice(regions))
            cands = _candidates(plan, rng, region, 1)
            if len(cands) == 0:
                continue
            a = cands[0]
            ang = float(rng.uniform(-math.pi, math.pi))
            length = float(rng.uniform(2.5, 6.0))
            b = a + direction(ang) * length
            line = a[None, :] + (b - a)[None, :] * np.linspace(0, 1, 40)[:, None]
            if np.min(plan.clearance_at(line)) < WALL_CLEARANCE:
                continue
            if any(not far_from_everything(q, -MIN_DISTANCE) for q in line[::4]):
                continue
            person = Person(len(people), "walking", float(rng.uniform(1.5, 1.85)),
                            np.array([a, b]), float(rng.uniform(0.5, 1.4)),
                            float(rng.uniform(0.3, 1.2)), float(rng.uniform(0.0, 20.0)), -1)
            wpos = person.position(all_t)
            if np.min(np.linalg.norm(wpos - apos, axis=1)) < WALKER_DISTANCE:
                continue
            v = seen(plan, cam, h, cpos, cyaw, person.position(frame_t), person.height)
            score = int(v.sum()) + 3 * places(cpos, v)
            if score > best_score:
                best, best_score = person, score
        if best is not None and best_score >= 20:
            people.append(best._replace(pid=len(people), track=pick_track(walker_tracks)))
    if not any(p.kind == "walking" for p in people):
        return None
    return people
