"""Survivors against a scenario's ground truth (docs/interfaces.md §6 targets): who was found,
how many times, how far off on the floor, and whether walkers are marked ``moving``.

Frames: the survivors' positions are in the frame of ``trajectory_tum.txt`` (the axes of the
camera SLAM started from, metres when metric). SLAM may start some frames into the scenario,
so that frame is brought onto the scenario's world by the rigid motion (rotation and
translation, no scale: a wrong scale still shows as floor error) that best fits the
trajectory to the true camera path (:func:`rigid_alignment`); without it they are compared
as they are. Floor error is the distance
in the ground plane (x, z); the scenario's camera has no roll or pitch, so y is the vertical.

A ground-truth person counts (is "seen") when at least ``min_frames`` frames show at least
``min_visible`` of them; nobody can be asked to find a person the camera never showed.
Survivors are assigned to seen people by the Hungarian method on floor distance, the
distance to a walker taken at the survivor's last frame, within ``gate_m``; a person with
more than one survivor within the gate (nearest-person rule) counts as found more than once.
"""

from typing import Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np


class SurvivorScore(NamedTuple):
    seen_standing: int             # standing people the camera showed
    seen_walking: int
    standing_found_once: int       # standing people with exactly one survivor
    standing_found_twice: int      # standing people with two or more survivors
    standing_missed: int
    walkers_found: int             # walkers with a survivor
    walkers_marked_moving: int     # of those, with moving = 1
    unmatched: int                 # survivors near no seen person
    floor_error_mean: float        # metres, over the matched standing people (nan if none)
    floor_error_max: float
    errors: Dict[int, float]       # person id -> floor error of its matched survivor

    def as_dict(self) -> dict:
        d = self._asdict()
        d["errors"] = {str(k): v for k, v in self.errors.items()}
        return d


def _track_of(people, person_id: int):
    rows = sorted((r for r in people if r.person_id == person_id), key=lambda r: r.frame)
    return np.array([r.frame for r in rows]), np.array([[r.x, r.z] for r in rows])


def rigid_alignment(trajectory, true_poses: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """(R, t) taking the trajectory's frame onto the truth's: the rigid fit (no scale) of the
    camera centres of ``trajectory`` [(frame index, time, T_wc)] to ``true_poses`` (n, 4, 4)."""
    from rescue_vslam.slam.evaluation import ate
    pairs = [(T[:3, 3], true_poses[i][:3, 3]) for i, _, T in trajectory if i < len(true_poses)]
    if len(pairs) < 3:
        raise ValueError("rigid_alignment needs at least 3 frames with a pose")
    est, ref = (np.array(v) for v in zip(*pairs))
    res = ate(est, ref, with_scale=False)
    return res.R, res.t


def score_survivors(survivors: Sequence, people: Sequence, gate_m: float = 1.0,
                    min_visible: float = 0.5, min_frames: int = 5,
                    alignment: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> SurvivorScore:
    """``survivors``: objects with ``position`` (3,), ``last_frame`` and ``moving`` (the
    tracker's :class:`~rescue_vslam.survivors.tracker.Survivor` or rows read back from
    survivors.csv); ``people``: the scenario's :class:`PersonRow` list (people.csv);
    ``alignment``: (R, t) from :func:`rigid_alignment`, applied to the positions first."""
    from scipy.optimize import linear_sum_assignment
    ids = sorted({r.person_id for r in people})
    seen = [i for i in ids
            if sum(1 for r in people if r.person_id == i and r.visible >= min_visible) >= min_frames]
    moving = {i: any(r.moving for r in people if r.person_id == i) for i in seen}
    tracks = {i: _track_of(people, i) for i in seen}

    def where(i: int, frame: int) -> np.ndarray:
        frames, xz = tracks[i]
        k = int(np.clip(np.searchsorted(frames, frame), 0, len(frames) - 1))
        return xz[k]

    S = list(survivors)
    D = np.full((len(S), len(seen)), np.inf)
    for a, s in enumerate(S):
        p = np.asarray(s.position, dtype=np.float64)
        if alignment is not None:
            p = alignment[0] @ p + alignment[1]
        for b, i in enumerate(seen):
            D[a, b] = float(np.hypot(*(p[[0, 2]] - where(i, int(s.last_frame)))))
    assigned = {}  # person index -> survivor index
    if len(S) and len(seen):
        cost = np.where(D <= gate_m, D, 1e6)
        rows, cols = linear_sum_assignment(cost)
        for a, b in zip(rows, cols):
            if cost[a, b] < 1e6:
                assigned[b] = a
    # duplicates: unassigned survivors whose nearest seen person is within the gate
    extra = {b: 0 for b in range(len(seen))}
    unmatched = 0
    used = set(assigned.values())
    for a in range(len(S)):
        if a in used:
            continue
        if len(seen) and D[a].min() <= gate_m:
            extra[int(np.argmin(D[a]))] += 1
        else:
            unmatched += 1
    once = twice = missed = w_found = w_moving = 0
    errors = {}  # type: Dict[int, float]
    for b, i in enumerate(seen):
        count = (1 if b in assigned else 0) + extra[b]
        if moving[i]:
            if b in assigned:
                w_found += 1
                w_moving += int(bool(S[assigned[b]].moving))
            continue
        if count == 0:
            missed += 1
        elif count == 1:
            once += 1
        else:
            twice += 1
        if b in assigned:
            errors[i] = float(D[assigned[b], b])
    errs = list(errors.values())
    n_walk = sum(1 for i in seen if moving[i])
    return SurvivorScore(len(seen) - n_walk, n_walk, once, twice, missed, w_found, w_moving,
                         unmatched, float(np.mean(errs)) if errs else float("nan"),
                         float(np.max(errs)) if errs else float("nan"), errors)


__all__ = ["SurvivorScore", "score_survivors", "rigid_alignment"]
