"""Survivors: person sightings, frame by frame, associated into tracks in the world frame
(docs/interfaces.md §6), one survivor per real person.

Every sighting has an error scale ``sigma`` (map units, 1 sigma): given (a placement knows how
far its foot point moves per pixel), else ``range_gain / n_sigma`` x its range (the foot
point's error grows with the distance from the camera).

Association is by world distance with the Hungarian method (scipy's linear_sum_assignment):
a sighting may join a track only within the gate ``gate_m + n_sigma x (sigma + the track's
own uncertainty)``, widened by ``walk_speed`` x the time since the track was last seen, by at
most ``max_extra_moving`` for a moving track or one with fewer than ``window`` sightings (too
short to tell), and ``max_extra_still`` for a still one (a person who stood still is looked
for where they stood; a walker, where it may have walked to). The distance is to the track's
robust position or its short-window one, and, for a track too short to tell, its last
sighting. All
tracks are matched at once, the cost being the distance, plus ``tentative_penalty`` for a
track not yet confirmed (a new track does not take a sighting from a confirmed one that is
about as close); what is left starts new tentative tracks. A track becomes a survivor, with
the next id (1, 2, ... in order of confirmation), once seen in ``confirm_frames`` frames; a
tentative track not seen for ``tentative_max_gap`` frames is dropped (a false detection), a
confirmed one never is (a person seen again a minute later gets their id back).

Loop closures: a sighting made with a keyframe is stored as the foot point in that keyframe's
camera frame; :meth:`SurvivorTracker.relocate` recomputes every sighting, hence every track,
from the keyframes' current poses after the map moved (or was scaled).

A track's position is robust: the weighted median (per axis, weights 1 / (gate_m / n_sigma +
sigma)^2) of its last ``window`` sightings for a still person, of its last ``short_window``
for a moving one; its uncertainty, 1.25 / sqrt(sum of 1 / sigma^2) over that window.
``moving``: one of its robust positions (the weighted median of ``window`` consecutive
sightings) lies more than ``moving_m`` from its first one, or the median of its last
``short_window`` sightings from that of its first ones (a walker seen in glimpses), beyond
``n_sigma_moving`` times the two positions' combined uncertainty (so that noise, which grows
with the range, does not make a standing person moving).
"""

from typing import Callable, Dict, List, NamedTuple, Optional, Sequence

import math

import numpy as np

_BIG = 1e12


class Sighting(NamedTuple):
    """One person detection placed in the world: ``position`` (3,), the detector's
    ``confidence``, ``range``, the distance from the camera, and ``sigma``, the position's
    error scale (None: from the range)."""
    position: np.ndarray
    confidence: float = 1.0
    range: float = 0.0
    sigma: Optional[float] = None

    @classmethod
    def from_placement(cls, placement, confidence: float) -> "Sighting":
        """The sighting of a :class:`~rescue_vslam.survivors.placement.Placement`."""
        return cls(placement.position, float(confidence), placement.range, placement.sigma)


class Survivor(NamedTuple):
    """A confirmed track, as survivors.csv and the ROS message report it."""
    id: int
    position: np.ndarray
    first_frame: int
    last_frame: int
    frames_seen: int
    best_confidence: float
    moving: bool


def weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per-column weighted median: values (k, n) or (n,), weights the same shape (> 0);
    -> (k,) or a float. On an exact half the two middle values are averaged."""
    v = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    one = v.ndim == 1
    if one:
        v, w = v[None], w[None]
    order = np.argsort(v, axis=1)
    vs = np.take_along_axis(v, order, axis=1)
    ws = np.take_along_axis(w, order, axis=1)
    cw = np.cumsum(ws, axis=1)
    half = 0.5 * cw[:, -1:]
    i = np.argmax(cw >= half * (1 - 1e-12), axis=1)
    rows = np.arange(len(v))
    lo = vs[rows, i]
    exact = np.isclose(cw[rows, i], half[:, 0], rtol=1e-12, atol=0) & (i + 1 < v.shape[1])
    hi = vs[rows, np.minimum(i + 1, v.shape[1] - 1)]
    out = np.where(exact, 0.5 * (lo + hi), lo)
    return float(out[0]) if one else out


def _wmedian3(points: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted median point of (n, 3) points."""
    return weighted_median(points.T, np.broadcast_to(weights, (3, len(weights))))


class Track:
    """A track's sightings (world and keyframe-relative) and its robust estimates; ``cfg`` is
    the tracker whose parameters it uses."""

    def __init__(self, key: int, cfg: "SurvivorTracker") -> None:
        self.key = key
        self.cfg = cfg
        self.id = 0                         # survivor id once confirmed
        self.frames = []                    # type: List[int]
        self.times = []                     # type: List[float]
        self.world = []                     # type: List[np.ndarray]
        self.sigmas = []                    # type: List[float]
        self.confidences = []               # type: List[float]
        self.keyframes = []                 # type: List[Optional[int]]
        self.local = []                     # type: List[Optional[np.ndarray]]
        self.anchor = None                  # type: Optional[np.ndarray]
        self.anchor_sigma = 0.0
        self.max_excess = -np.inf           # the largest displacement beyond its noise
        self.position = np.zeros(3)
        self.position_short = np.zeros(3)
        self.uncertainty = 0.0

    @property
    def confirmed(self) -> bool:
        return self.id > 0

    @property
    def frames_seen(self) -> int:
        return len(self.frames)

    @property
    def first_frame(self) -> int:
        return self.frames[0]

    @property
    def last_frame(self) -> int:
        return self.frames[-1]

    @property
    def last_time(self) -> float:
        return self.times[-1]

    @property
    def best_confidence(self) -> float:
        return max(self.confidences)

    @property
    def moving(self) -> bool:
        return self.max_excess > self.cfg.moving_m

    def _weights(self, sig: np.ndarray) -> np.ndarray:
        return 1.0 / (self.cfg.gate_m / self.cfg.n_sigma + sig) ** 2

    def _uncertainty(self, sig: np.ndarray) -> np.ndarray:
        """The uncertainty of a weighted median of sightings with errors ``sig`` (last axis)."""
        floor = 1e-3 * self.cfg.gate_m
        return 1.2533 / np.sqrt(np.sum(1.0 / np.maximum(sig, floor) ** 2, axis=-1))

    def _excess(self, m: np.ndarray, u: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(m - self.anchor, axis=-1)
        return d - self.cfg.n_sigma_moving * np.sqrt(u ** 2 + self.anchor_sigma ** 2)

    def add(self, frame: int, time: float, position: np.ndarray, sigma: float,
            confidence: float, keyframe: Optional[int], local: Optional[np.ndarray]) -> None:
        self.frames.append(int(frame))
        self.times.append(float(time))
        self.world.append(np.asarray(position, dtype=np.float64).reshape(3).copy())
        self.sigmas.append(float(sigma))
        self.confidences.append(float(confidence))
        self.keyframes.append(keyframe)
        self.local.append(local)
        W = self.cfg.window
        if len(self.world) >= W:
            sig = np.array(self.sigmas[-W:])
            m = _wmedian3(np.array(self.world[-W:]), self._weights(sig))
            u = float(self._uncertainty(sig))
            if self.anchor is None:
                self.anchor, self.anchor_sigma = m, u
            else:
                self.max_excess = max(self.max_excess, float(self._excess(m, u)))
        self.max_excess = max(self.max_excess, self._ends_excess())
        self._estimate()

    def _ends_excess(self) -> float:
        """How far the median of the last ``short_window`` sightings lies from that of the
        first ones, beyond their noise (-inf under two short windows): a person seen in
        short glimpses (a walker crossing the view) is moving when the glimpses are apart."""
        S = self.cfg.short_window
        if len(self.world) < 2 * S:
            return -np.inf
        sig0, sig1 = np.array(self.sigmas[:S]), np.array(self.sigmas[-S:])
        m0 = _wmedian3(np.array(self.world[:S]), self._weights(sig0))
        m1 = _wmedian3(np.array(self.world[-S:]), self._weights(sig1))
        u = math.hypot(float(self._uncertainty(sig0)), float(self._uncertainty(sig1)))
        return float(np.linalg.norm(m1 - m0)) - self.cfg.n_sigma_moving * u

    def _estimate(self) -> None:
        W, S = self.cfg.window, self.cfg.short_window
        P = np.array(self.world[-W:])
        sig = np.array(self.sigmas[-W:])
        w = self._weights(sig)
        self.position_short = _wmedian3(P[-S:], w[-S:])
        if self.moving:
            self.position, self.uncertainty = self.position_short, float(
                self._uncertainty(sig[-S:]))
        else:
            self.position, self.uncertainty = _wmedian3(P, w), float(self._uncertainty(sig))

    def refresh(self) -> None:
        """Recompute the robust estimates from all sightings (after they moved)."""
        W = self.cfg.window
        P = np.array(self.world)
        sig = np.array(self.sigmas)
        n = len(P)
        self.anchor, self.anchor_sigma, self.max_excess = None, 0.0, -np.inf
        if n >= W:
            idx = np.arange(W)[None, :] + np.arange(n - W + 1)[:, None]
            w = self._weights(sig)[idx]
            med = np.stack([weighted_median(P[idx, a], w) for a in range(3)], axis=1)
            u = self._uncertainty(sig[idx])
            self.anchor, self.anchor_sigma = med[0], float(u[0])
            if n > W:
                self.max_excess = float(np.max(self._excess(med[1:], u[1:])))
        self.max_excess = max(self.max_excess, self._ends_excess())
        self._estimate()


class SurvivorTracker:
    """Sightings per frame -> survivors in the world frame (see the module's doc).

    Lengths in map units (metres when metric), times in seconds (frame / ``fps`` unless
    :meth:`update` is given the time).
    """

    def __init__(self, gate_m: float = 1.0, range_gain: float = 0.05, n_sigma: float = 3.0,
                 walk_speed: float = 1.4, max_extra_moving: float = 2.0,
                 max_extra_still: float = 0.25, confirm_frames: int = 3,
                 tentative_max_gap: int = 5, tentative_penalty: float = 0.5, window: int = 10,
                 short_window: int = 3, moving_m: float = 1.0, n_sigma_moving: float = 2.0,
                 fps: float = 10.0) -> None:
        if not (gate_m > 0 and n_sigma > 0 and fps > 0) or range_gain < 0 or walk_speed < 0:
            raise ValueError("SurvivorTracker: gate_m, n_sigma, fps > 0; range_gain, "
                             "walk_speed >= 0")
        if confirm_frames < 1 or window < 1 or short_window < 1:
            raise ValueError("SurvivorTracker: confirm_frames, window, short_window >= 1")
        self.gate_m = float(gate_m)
        self.range_gain = float(range_gain)
        self.n_sigma = float(n_sigma)
        self.walk_speed = float(walk_speed)
        self.max_extra_moving = float(max_extra_moving)
        self.max_extra_still = float(max_extra_still)
        self.confirm_frames = int(confirm_frames)
        self.tentative_max_gap = int(tentative_max_gap)
        self.tentative_penalty = float(tentative_penalty)
        self.window = int(window)
        self.short_window = int(min(short_window, window))
        self.moving_m = float(moving_m)
        self.n_sigma_moving = float(n_sigma_moving)
        self.fps = float(fps)
        self._tracks = []                   # type: List[Track]
        self._next_key = 0
        self._next_id = 1

    # -- association ----------------------------------------------------------------------
    def sighting_sigma(self, sighting) -> float:
        """A sighting's error scale: its ``sigma``, else ``range_gain / n_sigma`` x range."""
        sigma = getattr(sighting, "sigma", None)
        if sigma is not None:
            return max(0.0, float(sigma))
        rng = float(getattr(sighting, "range", 0.0) or 0.0)
        return self.range_gain / self.n_sigma * max(0.0, rng)

    def gate(self, track: Track, sigma: float, time: float) -> float:
        """The association gate of a track for a sighting with error scale ``sigma``."""
        dt = max(0.0, time - track.last_time)
        # a track too short to tell still from walking may be walking
        walking = track.moving or track.frames_seen < self.window
        cap = self.max_extra_moving if walking else self.max_extra_still
        return (self.gate_m + self.n_sigma * (sigma + track.uncertainty)
                + min(self.walk_speed * dt, cap))

    def _match(self, positions: np.ndarray, sigmas: np.ndarray, time: float,
               free: List[int]) -> Dict[int, Track]:
        """Hungarian matching of the sightings ``free`` to the tracks: {sighting: track}."""
        tracks = self._tracks
        if not tracks or not free:
            return {}
        S = positions[free]
        A = np.array([t.position for t in tracks])
        B = np.array([t.position_short for t in tracks])
        dist = np.minimum(np.linalg.norm(A[:, None] - S[None], axis=2),
                          np.linalg.norm(B[:, None] - S[None], axis=2))
        # a track too short to tell still from walking may be where it was seen last
        short = np.array([t.frames_seen < self.window for t in tracks])
        if short.any():
            C = np.array([t.world[-1] for t in tracks])
            dist = np.where(short[:, None],
                            np.minimum(dist, np.linalg.norm(C[:, None] - S[None], axis=2)), dist)
        base = np.array([self.gate(t, 0.0, time) for t in tracks])
        gates = base[:, None] + self.n_sigma * sigmas[free][None, :]
        inside = dist <= gates
        if not inside.any():
            return {}
        penalty = np.array([0.0 if t.confirmed else self.tentative_penalty for t in tracks])
        cost = np.where(inside, dist + penalty[:, None], _BIG)
        from scipy.optimize import linear_sum_assignment
        rows, cols = linear_sum_assignment(cost)
        return {free[c]: tracks[r] for r, c in zip(rows, cols) if inside[r, c]}

    def update(self, frame: int, sightings: Sequence[Sighting], time: Optional[float] = None,
               keyframe_id: Optional[int] = None, keyframe_pose: Optional[np.ndarray] = None
               ) -> List[Optional[int]]:
        """Add one frame's sightings (frames in increasing order); returns, per sighting, its
        survivor id (None while its track is not confirmed, or for a non-finite one). With
        ``keyframe_id`` the sightings are also stored relative to that keyframe, whose
        camera-to-world pose now is ``keyframe_pose``."""
        t = float(frame) / self.fps if time is None else float(time)
        n = len(sightings)
        positions = np.array([np.asarray(s.position, dtype=np.float64).reshape(3)
                              for s in sightings]).reshape(n, 3)
        sigmas = np.array([self.sighting_sigma(s) for s in sightings]).reshape(n)
        confs = [float(getattr(s, "confidence", 1.0)) for s in sightings]
        ok = np.all(np.isfinite(positions), axis=1) & np.isfinite(sigmas)
        local = None
        if keyframe_id is not None:
            if keyframe_pose is None:
                raise ValueError("update: keyframe_id given without keyframe_pose")
            T = np.asarray(keyframe_pose, dtype=np.float64)
            local = (positions - T[:3, 3]) @ T[:3, :3]
        free = [i for i in range(n) if ok[i]]
        owner = self._match(positions, sigmas, t, free)      # sighting -> Track
        for i in free:
            if i in owner:
                continue
            track = Track(self._next_key, self)
            self._next_key += 1
            self._tracks.append(track)
            owner[i] = track
        for i, track in sorted(owner.items(), key=lambda item: item[1].key):   # oldest first
            track.add(frame, t, positions[i], sigmas[i], confs[i], keyframe_id,
                      None if local is None else local[i].copy())
            if not track.confirmed and track.frames_seen >= self.confirm_frames:
                track.id = self._next_id
                self._next_id += 1
        self._tracks = [tr for tr in self._tracks
                        if tr.confirmed or frame - tr.last_frame <= self.tentative_max_gap]
        return [owner[i].id if i in owner and owner[i].confirmed else None for i in range(n)]

    # -- the map moved ---------------------------------------------------------------------
    def relocate(self, resolve: Callable[[int], Optional[np.ndarray]],
                 scale: float = 1.0) -> None:
        """Recompute every track after the map moved: ``resolve(keyframe_id)`` gives that
        keyframe's current camera-to-world pose (None when unknown: those sightings keep their
        world position). ``scale`` is the factor the map was scaled by since the last call
        (keyframe-relative points scale with it; sightings without a resolvable keyframe are
        scaled about the world origin)."""
        scale = float(scale)
        poses = {}                          # type: Dict[int, Optional[np.ndarray]]
        for track in self._tracks:
            for k, kf in enumerate(track.keyframes):
                pose = None
                if kf is not None:
                    if kf not in poses:
                        got = resolve(kf)
                        poses[kf] = None if got is None else np.asarray(got, dtype=np.float64)
                    pose = poses[kf]
                    if scale != 1.0:
                        track.local[k] = track.local[k] * scale
                if pose is None:
                    if scale != 1.0:
                        track.world[k] = track.world[k] * scale
                    continue
                track.world[k] = pose[:3, :3] @ track.local[k] + pose[:3, 3]
            track.refresh()

    # -- results ---------------------------------------------------------------------------
    @property
    def tracks(self) -> List[Track]:
        """Every live track, tentative ones included (for inspection and tests)."""
        return list(self._tracks)

    def survivors(self) -> List[Survivor]:
        """The confirmed tracks, by id."""
        out = [Survivor(t.id, t.position.copy(), t.first_frame, t.last_frame, t.frames_seen,
                        t.best_confidence, t.moving)
               for t in self._tracks if t.confirmed]
        return sorted(out, key=lambda s: s.id)

    def __len__(self) -> int:
        return sum(1 for t in self._tracks if t.confirmed)


__all__ = ["Sighting", "Survivor", "SurvivorTracker", "Track", "weighted_median"]
