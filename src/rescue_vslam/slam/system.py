"""The SLAM system. Tracking and local mapping in the caller's thread; with ``threaded``,
local bundle adjustment runs in a worker process fed by a background thread
(:mod:`background_ba`: GTSAM holds the GIL while it optimises, so in a thread it would stall
tracking), and callers may extract the next image's features in another thread
(:meth:`extract`; OpenCV releases the GIL).
``local_mapping_thread`` moves local mapping and loop closing into a thread of their own as
well. ``threaded: false`` runs everything in the caller's thread, step by step, for
deterministic tests.

Outside this package the system is read through :meth:`SlamSystem.status` (a
:class:`SlamStatus`), :meth:`~SlamSystem.state_history`, the trajectories and the map points,
and driven through process / extract / process_frame and finish / close; its parts (tracker,
map, mapper) are its own."""

import queue
import threading
from typing import Dict, List, NamedTuple, Optional, Tuple

import numpy as np

from rescue_vslam.slam.background_ba import BackgroundBa, BaWorker
from rescue_vslam.slam.bundle_adjustment import local_ba_problem, optimise_pose
from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame, OrbExtractor, grey
from rescue_vslam.slam.geometry import (camera_centre, inv_T, make_T, motion_per_frame,
                                        rotation_angle_deg)
from rescue_vslam.slam.initialisation import Initialiser
from rescue_vslam.slam.keyframes import KeyframePolicy
from rescue_vslam.slam.local_mapping import LocalMapper
from rescue_vslam.slam.loop_closure import LoopCloser
from rescue_vslam.slam.map import KeyFrame, Map
from rescue_vslam.slam.place_recognition import (KeyframeDatabase, Vocabulary, check_vocabulary_patch,
                                vocabulary_for)
from rescue_vslam.slam.timing import StageTimers, limit_blas_threads
from rescue_vslam.slam.tracking import Tracker, TrackingState, project_points, relative_motion

MAX_REFINED_FRAMES = 5000  # frames whose matches are kept for the re-fit at the end (tens of MB)


class SlamStatus(NamedTuple):
    """Where a SLAM run stands (:meth:`SlamSystem.status`): the fields of the ROS message
    rescue_vslam/SlamStatus (docs/interfaces.md §5) and what a run's summary reports. Frames
    are named by their index (the order they were given in, from 0)."""
    state: TrackingState            # INITIALISING, TRACKING or LOST
    tracked_points: int             # map points the last frame was posed on (0 unless TRACKING)
    keyframes: int                  # good keyframes in the map
    map_points: int                 # alive map points
    loop_closures: int              # loops closed in this map
    frames: int                     # frames processed
    init_frame: Optional[int]       # the frame the map started at (its second view); None yet
    relocalisations: Tuple[int, ...]  # frames found again by relocalisation
    resets: Tuple[int, ...]         # frames at which a young map was dropped (SLAM started again)
    loop_pairs: Tuple[Tuple[int, int], ...]  # each loop: (frame of the keyframe that closed it,
                                             #             frame of the keyframe it closed to)
    bundle_adjustments: int         # local BA results put into this map


TURN_CHECK_DEG = 1.0  # a tracked step turned this much is checked for a turn on the spot
# ... and only where its translation moves the tracked points' pixels by more than twice
# what the rotation test tolerates (tracking.pure_rotation: 3 px)
TURN_HOLD_PARALLAX_PX = 6.0
TURN_STILL_PX = 3.0  # a predicted step that moves the pixels less than this: standing still
JOIN_KEYFRAMES = 12  # keyframes each side of a new map's start whose floor sets its scale


class SlamSystem:
    def __init__(self, camera: PinholeCamera, params, vocabulary: Optional[Vocabulary] = None,
                 seed: int = 0, ba_worker: Optional[BaWorker] = None) -> None:
        """``ba_worker``: a started worker process for the local BA (threaded only; the system
        owns it from here and closes it). Starting one takes ~0.6 s, which a ROS node pays
        before the first image comes rather than while frames go by."""
        self.camera = camera
        self.p = params
        self.seed = seed
        limit_blas_threads(1)
        self.timers = StageTimers()
        self.extractor = OrbExtractor(params.orb_features, params.orb_scale_factor,
                                      params.orb_levels, params.orb_fast_threshold,
                                      params.grid_cell_px,
                                      patch_size=params.orb_patch_size,
                                      edge_threshold=params.orb_edge_threshold)
        if vocabulary is None:
            vocabulary = vocabulary_for(params)
        else:
            check_vocabulary_patch(vocabulary, params.orb_patch_size)
        self.vocabulary = vocabulary
        # the pipelined local BA and its worker process (threaded only; kept over resets)
        self.background = BackgroundBa.for_system(params, ba_worker, self.timers)
        self._new_map()
        self.states = []  # type: List[str]
        self.relocalisations = []  # type: List[int]
        self.resets = []  # type: List[int]  # frames at which a young map was dropped
        # maps given up when lost (``new_map_when_lost``), oldest first: each one's poses,
        # keyframes and points in its own frame, and where the next map's first camera was
        # in it (see :meth:`_archive_map`)
        self.segments = []  # type: List[dict]
        self.new_maps = []  # type: List[int]  # frames at which a new map took over
        self.held_centres = []  # type: List[int]  # tracked frames turned on the spot
        self.n_frames = 0
        self._n_extracted = 0
        self._queue = queue.Queue()  # type: queue.Queue
        self._busy = threading.Event()
        self._thread = None  # type: Optional[threading.Thread]
        self._error = None  # type: Optional[BaseException]
        self._must_wait = False
        if params.threaded and params.local_mapping_thread:
            self._thread = threading.Thread(target=self._mapping_loop, name="local-mapping",
                                            daemon=True)
            self._thread.start()

    def _new_map(self) -> None:
        """An empty map and everything that works on it (at start and at a reset)."""
        p, camera = self.p, self.camera
        # keyframe ids stay unique over the maps of a run (a reset or a new map goes on
        # counting): whatever is kept by keyframe id (survivors) never meets another map's
        first_id = self.map.next_kf_id if getattr(self, "map", None) is not None else 0
        self.map = Map(scale_factor=p.orb_scale_factor, n_levels=p.orb_levels)
        self.map.next_kf_id = first_id
        self._frames_cache = None  # type: Optional[tuple]
        self._pair_floors = {}  # type: dict  # (keyframe id, keyframe id) -> floor depth
        self._thumb_K = None  # type: Optional[np.ndarray]
        self.database = KeyframeDatabase(self.vocabulary)
        self.initialiser = Initialiser(camera, p)
        self.tracker = Tracker(camera, self.map, p, self.timers)
        self.policy = KeyframePolicy(p)
        bg = self.background
        self.mapper = LocalMapper(camera, self.map, p, self.timers, self.vocabulary,
                                  self.database, bg.run if bg is not None else None, bg)
        self.loop_closer = LoopCloser(camera, self.map, p, self.timers, self.vocabulary,
                                      self.database, self.seed) if p.loop_closure else None
        self.state = TrackingState.INITIALISING
        self.last_kf = None  # type: Optional[KeyFrame]
        self.frames = []  # type: List[Tuple[int, float, int, np.ndarray]]
        # the map points each recent tracked frame was posed on, for the re-fit at the end:
        # frame index -> (point ids, ideal pixels, keypoint scales); the last
        # MAX_REFINED_FRAMES frames only, so a long run's memory stays bounded
        self._frame_matches = {}  # type: dict
        self.init_frame = None  # type: Optional[int]
        self.last_tracked = None  # type: Optional[int]  # the last frame tracked on this map
        self._version = 0

    def _reset(self) -> None:
        """Drop a young map that tracking lost (ORB-SLAM resets when lost with few keyframes:
        such a map is more likely wrong than worth finding again). Its poses go with it."""
        if self._thread is not None:
            self._queue.join()
        if self.background is not None:
            self.background.discard()  # the pending BA is for the old map
        self._new_map()

    # ---- background work ----
    def _mapping_step(self, kf: KeyFrame) -> None:
        # like ORB-SLAM: bundle adjustment only once no newer keyframe waits for the mapping
        # thread; pipelined BA (threaded) starts one for every keyframe
        self.mapper.process(kf, run_ba=self.mapper.background is not None or self._queue.empty())
        if self.loop_closer is not None:
            self.loop_closer.process(kf)

    def _mapping_loop(self) -> None:
        while True:
            kf = self._queue.get()
            if kf is None:
                return
            self._busy.set()
            try:
                self._mapping_step(kf)
            except BaseException as exc:  # surfaced by finish()
                self._error = exc
            finally:
                self._busy.clear()
                self._queue.task_done()

    def mapper_idle(self) -> bool:
        """No keyframe waits for the local-mapping thread (always true without that thread)."""
        return self._queue.empty() and not self._busy.is_set()

    def mapper_queue(self) -> int:
        return self._queue.qsize()

    # ---- per frame ----
    def process(self, image: np.ndarray, timestamp: float) -> Optional[np.ndarray]:
        """Track one image; the camera-to-world pose (4x4) or None."""
        return self.process_frame(self.extract(image, timestamp))

    def extract(self, image: np.ndarray, timestamp: float,
                people: Optional[np.ndarray] = None) -> Frame:
        """The image's ORB features (OpenCV releases the GIL: a caller may extract the next
        image in another thread while this one is tracked). Call in frame order. ``people``:
        the frame's person boxes (N x 4, x1 y1 x2 y2 pixels); with ``mask_people`` their
        keypoints are not used for tracking or mapping."""
        index = self._n_extracted
        self._n_extracted += 1
        exclude = people if self.p.mask_people else None
        with self.timers.time("features"):
            if not self._floor_views_wanted():
                return self.extractor.extract(image, self.camera, index, timestamp, exclude)
            from rescue_vslam.survivors.floor_views import thumbnail, thumbnail_K
            image = grey(image)    # once, for the features and the picture
            frame = self.extractor.extract(image, self.camera, index, timestamp, exclude)
            frame.thumb = thumbnail(image)
            if self._thumb_K is None:
                self._thumb_K = thumbnail_K(self.camera.K, frame.size)
            return frame

    def _floor_views_wanted(self) -> bool:
        """Keyframes keep a half-size picture where new maps are chained by the floor: a map
        without floor points may still show its floor moving (survivors/floor_views.py).
        Not for a distorted camera (the homography is the pinhole camera's)."""
        return bool(self.p.camera_height_m) and self._new_maps_wanted() \
            and not self.camera.has_distortion

    def process_frame(self, frame: Frame) -> Optional[np.ndarray]:
        """Track one frame from :meth:`extract`; the camera-to-world pose (4x4) or None."""
        if self._error is not None:
            raise self._error
        self.n_frames += 1
        if self.background is not None and self._thread is None:
            # the previous keyframe's BA goes into the map at its fixed frame (with a mapping
            # thread, that thread applies it when it maps the next keyframe)
            self.background.apply_if_due(frame.index, self.mapper.apply_ba)
        ok = False
        reset = False
        if self.state == TrackingState.INITIALISING:
            ok = self._initialise(frame)
        else:
            with self.map.lock:
                self._rebase_after_correction()
                if self.state == TrackingState.TRACKING:
                    ok = self.tracker.track(frame)
                if not ok:
                    ok = self._relocalise(frame)
                    if ok:
                        self.relocalisations.append(frame.index)
                self.state = TrackingState.TRACKING if ok else TrackingState.LOST
                if ok:
                    self.initialiser.reset()
                    if self.p.hold_centre_in_turns:
                        self._hold_centre_if_turning(frame)
                    self._record(frame)
                    self._maybe_keyframe(frame)
                if not ok:
                    # a failed search leaves this map's point ids on the frame; the frame may
                    # become a new map's first view (seen: an id past the new map's size)
                    frame.point_ids[:] = -1
                reset = not ok and not self.segments and \
                    0 < len(self.map.good_keyframes()) <= self.p.reset_when_lost_keyframes
            if not ok and not reset and self._new_maps_wanted():
                self._dead_reckon(frame)
                self._start_new_map(frame)
        if reset:
            self.resets.append(frame.index)
            self._reset()
            self.initialiser.try_initialise(frame)  # this frame: the new reference
        if self._must_wait:
            # the map is about to run out under tracking: let local mapping catch up (outside
            # the map lock) instead of losing track; costs frame rate only when needed
            self._must_wait = False
            with self.timers.time("wait_for_mapping"):
                self._queue.join()
        if self.state != TrackingState.INITIALISING:
            self.tracker.update_motion(frame)
        self.states.append(self.state.value)
        if not ok or frame.T_cw is None:
            return None
        return self._in_first_map(inv_T(frame.T_cw))

    def _new_maps_wanted(self) -> bool:
        """``new_map_when_lost``, where null means: when the scale of a new map can be
        measured (``camera_height_m``)."""
        if self.p.new_map_when_lost is None:
            return bool(self.p.camera_height_m)
        return bool(self.p.new_map_when_lost)

    def _record(self, frame: Frame) -> None:
        ref = self.tracker.reference or self.last_kf
        frame.ref_kf = ref.id
        frame.T_rel = frame.T_cw @ inv_T(ref.T_cw)
        self.frames.append((frame.index, frame.timestamp, ref.id, frame.T_rel))
        self.last_tracked = frame.index
        if self.p.final_frame_refinement:
            k = np.flatnonzero(frame.point_ids >= 0)
            # compact (13 bytes a match): point id, ideal pixel, pyramid level
            self._frame_matches[frame.index] = (frame.point_ids[k].astype(np.int32),
                                                frame.uv[k].astype(np.float32),
                                                frame.octave[k].astype(np.uint8),
                                                frame.scale_factor)
            if len(self._frame_matches) > MAX_REFINED_FRAMES:
                del self._frame_matches[next(iter(self._frame_matches))]

    def _rebase_after_correction(self) -> None:
        if self.map.correction_version == self._version:
            return
        self._version = self.map.correction_version
        last = self.tracker.last_frame
        if last is not None and last.T_cw is not None and hasattr(last, "ref_kf"):
            last.T_cw = last.T_rel @ self.map.resolved_pose(last.ref_kf)

    def _hold_centre_if_turning(self, frame: Frame) -> None:
        """A tracked frame turned since the previous one whose step neither the motion model
        nor the views have, takes the previous camera centre and the views' rotation
        (``hold_centre_in_turns``): see the key's note."""
        last = self.tracker.last_frame
        if last is None or last.T_cw is None or frame.T_cw is None \
                or frame.index - last.index != 1:
            return
        step = frame.T_cw @ inv_T(last.T_cw)
        if rotation_angle_deg(step[:3, :3]) < TURN_CHECK_DEG:
            return
        pids = frame.point_ids[frame.point_ids >= 0]
        if len(pids) < self.p.min_tracked_points:
            return
        X = self.map.pos[pids]
        R = frame.T_cw[:3, :3]
        centre = camera_centre(last.T_cw)
        still = make_T(R, -R @ centre)              # the same rotation, no step
        # 1. does the tracked translation show in the tracked points' pixels at all? Under
        # twice the rotation test's tolerance the views cannot tell it from none (far scene)
        if self._pixel_gap(X, frame.T_cw, still) < TURN_HOLD_PARALLAX_PX:
            return
        # 2. did the motion model expect none (the camera standing, or turning on the
        # spot)? A step it predicts (walking on through a turn) is not questioned: where a
        # rotation mimics a step (bas-relief), only this prior can tell them apart
        v = self.tracker.velocity
        if v is not None:
            predicted = camera_centre(v @ last.T_cw)
            if self._pixel_gap(X, make_T(R, -R @ predicted), still) >= TURN_STILL_PX:
                return
        # 3. do the views show a rotation about the camera centre alone?
        motion = relative_motion(last, frame, self.camera, self.p.match_ratio,
                                 self.p.match_max_hamming, self.p.min_tracked_points)
        if motion is None or motion[1] is not None:
            return
        R_views = motion[0] @ last.T_cw[:3, :3]
        frame.T_cw = make_T(R_views, -R_views @ centre)
        self.held_centres.append(frame.index)

    def _pixel_gap(self, X: np.ndarray, T_a: np.ndarray, T_b: np.ndarray) -> float:
        """Median pixel distance between points X projected with pose T_a and with T_b
        (0 where fewer than ``min_tracked_points`` are in front of both)."""
        uv_a, ok_a = project_points(X, T_a, self.camera)
        uv_b, ok_b = project_points(X, T_b, self.camera)
        both = ok_a & ok_b
        if np.count_nonzero(both) < self.p.min_tracked_points:
            return 0.0
        return float(np.median(np.linalg.norm(uv_a[both] - uv_b[both], axis=1)))

    def _relocalise(self, frame: Frame) -> bool:
        if len(frame) < 20:
            return False
        bow, _ = self.vocabulary.bow(frame.desc)
        cands = [self.map.keyframes[k] for k, _ in self.database.query(bow, max_results=5)]
        cands = [k for k in cands if not k.bad]
        if self.last_kf is not None and not self.last_kf.bad and self.last_kf not in cands:
            cands.append(self.last_kf)
        return self.tracker.relocalise(frame, cands)

    # ---- lost with a map worth keeping: poses held on, then a new map chained to it ----
    def _dead_reckon(self, frame: Frame) -> None:
        """A pose for a lost frame, in this map's frame, from the last frame with one: turned
        by the rotation that alone explains their matches (a turn on the spot; the camera
        centre stays), else moved by their essential matrix's motion as far as this map's
        cruising speed goes in the time between them, else moved on at the last velocity. Kept relative to the last
        reference keyframe, as tracked frames are; not a tracked pose (state stays LOST, no
        matches for the re-fit at the end)."""
        last = self.tracker.last_frame
        ref = self.tracker.reference or self.last_kf
        if last is None or last.T_cw is None or ref is None or frame.index - last.index != 1:
            return
        step = relative_motion(last, frame, self.camera, self.p.match_ratio,
                               self.p.match_max_hamming, self.p.min_tracked_points)
        if step is not None:
            R, t_dir = step
            T_step = np.eye(4)
            T_step[:3, :3] = R
            if t_dir is not None:
                # the direction from the views, the length at this map's cruising speed
                dt = frame.timestamp - last.timestamp
                if dt > 0:
                    T_step[:3, 3] = t_dir * dt * _cruise_speed(self._local_trajectory(last=100))
            T = T_step @ last.T_cw
        else:
            v = self.tracker.velocity if self.tracker.velocity is not None else np.eye(4)
            T = v @ last.T_cw
        frame.T_cw = T
        frame.ref_kf = ref.id
        frame.T_rel = T @ inv_T(ref.T_cw)
        self.frames.append((frame.index, frame.timestamp, ref.id, frame.T_rel))

    def _start_new_map(self, frame: Frame) -> None:
        """While lost, the initialiser looks for a new two-view start among the lost frames
        (relocalisation in this map is still tried first on every frame). Once it finds one
        from a reference that has a pose here, this map is closed (:meth:`_archive_map`) and
        the new one takes over, its first camera placed at that pose (ORB-SLAM3's Atlas in
        its simplest form: a new map rather than none; the maps are not merged)."""
        init = self.initialiser
        res = init.try_initialise(frame)
        if res is None:
            return
        ref = init.reference
        if ref is None or getattr(ref, "T_rel", None) is None or not hasattr(ref, "ref_kf") \
                or ref.ref_kf not in self.map.keyframes:
            init.reset()
            return
        self._archive_map(ref)
        self._new_map()
        self.initialiser = init
        if self._bootstrap(frame, res):
            self.new_maps.append(frame.index)
            # the closed map is not resumed any more: what the segment keeps (poses,
            # keyframes, points) is enough, and the rest (keyframes' features, the
            # database, ...) would be held for the rest of the run, once per new map
            self.segments[-1].pop("resume", None)
        else:
            # no map after all: the archived map is the last; the next start is chained to it
            self.segments.pop()["resume"](self)

    def _archive_map(self, anchor: Frame) -> None:
        """Close this map: its last BA, a global BA and the re-fit of its frames (as at the end
        of a run), then its trajectory, keyframes and points, each in its own frame, and the
        pose of ``anchor`` (the next map's first camera) in it."""
        if self._thread is not None:
            self._queue.join()
        self.mapper.finish_background_ba()
        if self.p.final_global_ba and self.last_kf is not None:
            self.global_ba()
        if self.p.final_frame_refinement:
            self.refine_frame_poses()
        with self.map.lock:
            T_wc_anchor = inv_T(anchor.T_rel @ self.map.resolved_pose(anchor.ref_kf))
        state = (self.map, self.database, self.initialiser, self.tracker, self.policy,
                 self.mapper, self.loop_closer, self.state, self.last_kf, self.frames,
                 self._frame_matches, self.init_frame, self._version)

        def resume(system: "SlamSystem") -> None:
                (system.map, system.database, system.initialiser, system.tracker, system.policy,
             system.mapper, system.loop_closer, system.state, system.last_kf, system.frames,
             system._frame_matches, system.init_frame, system._version) = state

        points = self.map.alive_positions().copy()
        kf_poses = self._local_keyframe_poses()
        # the pictures by the join, measured only if a join lacks floor points (cached a pair)
        views = [self._floor_views(first=True), self._floor_views(first=False)]
        self.segments.append({
            "floor_views": views,
            "trajectory": self._local_trajectory(), "keyframes": self._local_keyframes(),
            "points": points, "loops": len(self.map.loops), "keyframe_poses": kf_poses,
            "floor": _floor_near_join(points, [kf_poses[k] for k in sorted(kf_poses)], self.p,
                                      last=True),
            "anchor": T_wc_anchor, "last_tracked": self.last_tracked, "resume": resume})

    def _initialise(self, frame: Frame) -> bool:
        res = self.initialiser.try_initialise(frame)
        if res is None:
            return False
        return self._bootstrap(frame, res)

    def _bootstrap(self, frame: Frame, res) -> bool:
        ref = self.initialiser.reference
        mp = self.map
        target = self.p.metric_depth_prior if self.p.metric_depth_prior else 1.0
        boot = mp.bootstrap(ref, frame, res.T_cw, res.points, res.idx_ref, res.idx_cur,
                            self._two_view_ba, target, self.p.init_min_points // 2)
        if boot is None:
            self.initialiser.reset()
            return False
        kf0, kf1 = boot.first, boot.second
        with mp.lock:
            for kf in (kf0, kf1):
                kf.bow, kf.words = self.vocabulary.bow(kf.desc)
                self.database.add(kf.id, kf.bow)
            self.mapper.recent_points.append(boot.point_ids)
            self.tracker.start_from(frame, kf0, kf1, boot.n_alive)
            self.last_kf = kf1
            self.policy.on_new_keyframe(kf1, mp)
            self.state = TrackingState.TRACKING
            self.init_frame = frame.index
            ref.ref_kf, ref.T_rel = kf0.id, np.eye(4)
            self.frames.append((ref.index, ref.timestamp, kf0.id, np.eye(4)))
            self._record(frame)
            self._pose_frames_seen_before_the_map(ref, frame, kf0, kf1)
        return True

    def _two_view_ba(self, kf1: KeyFrame) -> None:
        """A full BA of the map's two views, solved in this thread: nothing else runs yet."""
        self.mapper.local_ba(kf1, all_keyframes=True, iterations=20, runner=local_ba_problem)

    def _pose_frames_seen_before_the_map(self, ref: Frame, cur: Frame, kf0: KeyFrame,
                                         kf1: KeyFrame) -> None:
        """Poses, from the new map, for the frames seen while initialising: those between the
        two views (too little parallax yet), guessed on the two views' motion spread evenly,
        and those before the first view, tracked backwards from it frame by frame at the same
        velocity until one is lost. The trajectory then starts where the map's points were
        first seen rather than with a gap; nothing goes into the map."""
        mp = self.map
        span = cur.index - ref.index
        step = motion_per_frame(kf1.T_cw, max(span, 1))
        back = inv_T(step)
        pids = np.flatnonzero(mp.alive[: mp.n_points])
        seen = {f.index: f for f in self.initialiser.history}
        posed = []
        for k in range(1, span):
            f = seen.get(ref.index + k)
            T = None if f is None else self.tracker.pose_from_map(
                f, np.linalg.matrix_power(step, k), pids)
            if T is not None:
                kf = kf0 if 2 * k < span else kf1
                posed.append((f.index, f.timestamp, kf.id, T @ inv_T(kf.T_cw)))
        earlier = []
        T = kf0.T_cw
        for index in range(ref.index - 1, -1, -1):
            f = seen.get(index)
            T = None if f is None else self.tracker.pose_from_map(f, back @ T, pids)
            if T is None:
                break
            earlier.append((f.index, f.timestamp, kf0.id, T @ inv_T(kf0.T_cw)))
        self.frames[0:0] = earlier[::-1]
        self.frames[len(earlier) + 1:len(earlier) + 1] = posed
        self.initialiser.reset()  # its frames are not needed any more

    def _maybe_keyframe(self, frame: Frame) -> None:
        mp = self.map
        reasons = self.policy.reasons(frame, self.last_kf, self.tracker.reference, mp,
                                      self.tracker.n_inliers, self.mapper_idle(),
                                      self.mapper_queue())
        if not reasons:
            return
        kf = mp.add_keyframe(frame, frame.T_cw)
        kf.point_ids[:] = -1
        for k in np.flatnonzero(frame.point_ids >= 0).tolist():
            pid = int(frame.point_ids[k])
            if mp.alive[pid] and kf.id not in mp.obs[pid]:
                mp.add_observation(pid, kf, k)
        self.last_kf = kf
        self.tracker.reference = kf
        frame.ref_kf = kf.id
        frame.T_rel = np.eye(4)
        self.frames[-1] = (frame.index, frame.timestamp, kf.id, np.eye(4))
        self.policy.on_new_keyframe(kf, mp)
        if self._thread is not None:
            if not self.mapper_idle() and self.tracker.n_inliers < 4 * self.p.min_tracked_points:
                self._must_wait = True
            self._queue.put(kf)
        else:
            self._mapping_step(kf)

    # ---- end of run and results ----
    def finish(self) -> None:
        if self._thread is not None:
            self._queue.join()
            self._queue.put(None)
            self._thread.join()
            self._thread = None
        self._stop_background_ba()
        if self._error is None and self.p.final_global_ba \
                and self.last_kf is not None:
            self.global_ba()
        if self._error is None and self.p.final_frame_refinement:
            self.refine_frame_poses()
        if self.background is not None:
            self.background.close()  # the worker process too
        if self._error is not None:
            raise self._error

    def global_ba(self, iterations: int = 20) -> None:
        """Bundle adjustment of every good keyframe and point (the end of a run)."""
        with self.timers.time("global_ba"):
            self.mapper.local_ba(self.last_kf, all_keyframes=True, iterations=iterations)

    def refine_frame_poses(self) -> int:
        """Every tracked frame that is not a keyframe re-fitted to the final map: its pose is
        kept relative to its reference keyframe, which the BAs moved, but was estimated once,
        online, against points the BAs moved too. A motion-only robust fit to the same matches
        (those still alive) replaces that relative pose. Returns how many frames were
        re-fitted."""
        mp, p = self.map, self.p
        n = 0
        with self.timers.time("global_ba"), mp.lock:
            for idx, (i, t, ref, T_rel) in enumerate(self.frames):
                matches = self._frame_matches.get(i)
                kf = mp.keyframes.get(ref)
                if matches is None or kf is None or (not kf.bad and kf.frame_index == i):
                    continue  # posed before the map, too old, or a keyframe (in the BA)
                pids, uv, octave, scale_factor = matches
                sigma = (scale_factor ** octave.astype(np.int64)).astype(np.float32)
                alive = mp.alive[pids]
                if np.count_nonzero(alive) < p.min_tracked_points:
                    continue
                T_ref = mp.resolved_pose(ref)
                T, inl = optimise_pose(T_rel @ T_ref, mp.pos[pids[alive]], uv[alive],
                                       sigma[alive], self.tracker.K4, huber=p.ba_huber_px)
                if np.count_nonzero(inl) < p.min_tracked_points:
                    continue
                self.frames[idx] = (i, t, ref, T @ inv_T(T_ref))
                n += 1
        return n

    def _stop_background_ba(self) -> None:
        """The last pipelined BA into the map (unless a run failed); its worker process stays
        for the final global BA."""
        if self.background is not None:
            try:
                self.background.stop(self.mapper.apply_ba if self._error is None else None)
            except Exception as exc:  # surfaced by finish(), like the mapping thread's errors
                self._error = exc

    def close(self) -> None:
        """Stop the background work (also after an error); never raises."""
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join(timeout=30)
            self._thread = None
        if self.background is not None:
            self.background.close()

    def _local_trajectory(self, last: Optional[int] = None
                          ) -> List[Tuple[int, float, np.ndarray]]:
        """This map's poses (camera-to-world), all of them or the ``last`` ones only (what a
        lost frame needs: resolving a long mission's every pose per frame costs O(run))."""
        with self.map.lock:
            rows = self.frames if last is None else self.frames[-last:]
            return [(i, t, inv_T(T_rel @ self.map.resolved_pose(ref)))
                    for i, t, ref, T_rel in rows]

    def _local_keyframes(self) -> List[Tuple[int, float, np.ndarray]]:
        with self.map.lock:
            kfs = sorted(self.map.good_keyframes(), key=lambda k: k.frame_index)
            return [(k.frame_index, k.timestamp, inv_T(k.T_cw)) for k in kfs]

    def _map_frames(self) -> List[Tuple[float, np.ndarray, np.ndarray]]:
        """Each map's similarity into the first map's frame, oldest first: (scale, rotation,
        translation) taking a point x of that map to scale · R x + t. A new map starts at the
        pose its first camera had in the map before it. Its scale, which a monocular map
        cannot carry over a turn on the spot (no view in common), comes from the floor where
        ``camera_height_m`` is set and both maps have one near the join (the camera stands as
        high above each map's floor), else from the camera's speed: the map's cruising speed
        (the 90th percentile of its speeds between consecutive frames) made equal to the map
        before it's. Cached until the current map gains a keyframe or is corrected."""
        if not self.segments:
            return [(1.0, np.eye(3), np.zeros(3))]
        key = (len(self.segments), len(self.map.keyframes), self.map.correction_version)
        if self._frames_cache is not None and self._frames_cache[0] == key:
            return self._frames_cache[1]
        trajs = [seg["trajectory"] for seg in self.segments] + [self._local_trajectory()]
        speeds = [_cruise_speed(tr) for tr in trajs]
        with self.map.lock:
            now = self._local_keyframe_poses()
            floor_now = _floor_near_join(self.map.alive_positions(),
                                         [now[k] for k in sorted(now)], self.p, last=False)
        floors = [seg["floor"] for seg in self.segments] + [floor_now]
        out = [(1.0, np.eye(3), np.zeros(3))]
        for k in range(1, len(trajs)):
            s0, R0, t0 = out[-1]
            A = self.segments[k - 1]["anchor"]
            R = R0 @ A[:3, :3]
            # the floor seen moving in the pictures: the closing map's last keyframes, the
            # next map's first ones (computed once a pair; None where too few pairs show it)
            seen = (None, None)
            if floors[k] is None or floors[k - 1] is None:
                seen = (self._seen_floor(self.segments[k - 1]["floor_views"][1]),
                        self._seen_floor(self.segments[k]["floor_views"][0]
                                         if k < len(self.segments)
                                         else self._floor_views(first=True)))
            if floors[k] is not None and floors[k - 1] is not None:
                # (making the two floors parallel as well was tried and made the join's
                # rotation worse: docs/experiments.md, 2026-12-16)
                ratio = floors[k - 1][0] / floors[k][0]
            elif seen[0] is not None and seen[1] is not None:
                ratio = seen[0] / seen[1]
            elif speeds[k] > 0 and speeds[k - 1] > 0:
                ratio = speeds[k - 1] / speeds[k]
            else:
                ratio = 1.0
            out.append((s0 * ratio, R, s0 * (R0 @ A[:3, 3]) + t0))
        self._frames_cache = (key, out)
        return out

    def _floor_views(self, first: bool) -> Optional[tuple]:
        """This map's first (or last) ``JOIN_KEYFRAMES`` keyframes' pictures and poses, for
        :meth:`_seen_floor`: ((frame index, picture, T_cw) ..., keyframe ids); None without
        pictures."""
        if not self._floor_views_wanted():
            return None
        with self.map.lock:
            kfs = sorted(self.map.good_keyframes(), key=lambda k: k.frame_index)
            kfs = kfs[:JOIN_KEYFRAMES] if first else kfs[-JOIN_KEYFRAMES:]
            views = [(k.frame_index, k.thumb, k.T_cw.copy()) for k in kfs]
        if sum(1 for v in views if v[1] is not None) < 2:
            return None
        return views, [k.id for k in kfs]

    def seen_floor_depth(self) -> Optional[float]:
        """The floor's depth under the cameras in the first map's units, from how it moves in
        the keyframes' pictures (:meth:`_seen_floor`): each map's first and last keyframes by
        its joins, scaled into the first map's frame, the median over the maps that show it;
        None where none does (or no pictures are kept). For a whole map without floor points
        (its metric scale then rests on this)."""
        if not self._floor_views_wanted():
            return None
        frames = self._map_frames()
        found = []
        parts = [seg["floor_views"] for seg in self.segments] + \
            [[self._floor_views(first=True), self._floor_views(first=False)]]
        for k, (first, last) in enumerate(parts):
            depths = [d for d in (self._seen_floor(first), self._seen_floor(last))
                      if d is not None]
            if depths:
                found.append(frames[k][0] * float(np.median(depths)))
        return float(np.median(found)) if found else None

    def _seen_floor(self, views: Optional[tuple]) -> Optional[float]:
        """The floor's depth under ``views`` (from :meth:`_floor_views`) in their map's units,
        from how it moves between the pictures (survivors/floor_views.py); None where too few
        pairs show it."""
        if views is None or self._thumb_K is None:
            return None
        from rescue_vslam.survivors.floor_views import views_floor_depth
        with self.timers.time("floor_views"):
            return views_floor_depth(views[0], self._thumb_K, self._pair_floors, views[1])

    def _in_first_map(self, T_wc: np.ndarray, k: Optional[int] = None) -> np.ndarray:
        """A camera-to-world pose of map ``k`` (default: the current one) in the first map's
        frame, where every pose this system hands out lives."""
        if not self.segments:
            return T_wc
        s, R, t = self._map_frames()[len(self.segments) if k is None else k]
        G = np.eye(4)
        G[:3, :3] = R @ T_wc[:3, :3]
        G[:3, 3] = s * (R @ T_wc[:3, 3]) + t
        return G

    def _chained(self, parts) -> List[Tuple[int, float, np.ndarray]]:
        """``parts`` (one list of (index, timestamp, camera-to-world) per map, oldest first)
        in the first map's frame. A frame posed by two maps takes the newer map's pose only
        where the older one had no tracked pose for it (past its last tracked frame)."""
        frames = self._map_frames()
        by_index = {}  # type: dict
        for k, part in enumerate(parts):
            s, R, t = frames[k]
            last_tracked = self.segments[k]["last_tracked"] if k < len(self.segments) \
                else None
            for i, ts, T in part:
                G = np.eye(4)
                G[:3, :3] = R @ T[:3, :3]
                G[:3, 3] = s * (R @ T[:3, 3]) + t
                if i in by_index and by_index[i][0] == "tracked":
                    continue
                tracked = last_tracked is None or i <= last_tracked
                by_index[i] = ("tracked" if tracked else "held", ts, G)
        return [(i, by_index[i][1], by_index[i][2]) for i in sorted(by_index)]

    def trajectory(self) -> List[Tuple[int, float, np.ndarray]]:
        """(frame index, timestamp, camera-to-world 4x4) of every frame with a pose, with the
        final (optimised) keyframe poses; with several maps, all in the first map's frame."""
        if not self.segments:
            return self._local_trajectory()
        return self._chained([seg["trajectory"] for seg in self.segments]
                             + [self._local_trajectory()])

    def recent_trajectory(self, keyframes: int, limit: int) -> Optional[List[Tuple[int, float,
                                                                              np.ndarray]]]:
        """The latest entries of :meth:`trajectory`: back to the frames posed on the
        ``keyframes``-th newest reference keyframe (what a local BA moves), at most ``limit``;
        the cost does not grow with the run. None with several maps (chaining them moves
        every pose: ask :meth:`trajectory`)."""
        if self.segments:
            return None
        out, refs = [], set()
        with self.map.lock:
            for i, t, ref, T_rel in reversed(self.frames):
                if ref not in refs:
                    if len(refs) >= keyframes:
                        break
                    refs.add(ref)
                out.append((i, t, inv_T(T_rel @ self.map.resolved_pose(ref))))
                if len(out) >= limit:
                    break
        out.reverse()
        return out

    def keyframe_trajectory(self) -> List[Tuple[int, float, np.ndarray]]:
        if not self.segments:
            return self._local_keyframes()
        frames = self._map_frames()
        out = []
        for k, part in enumerate([seg["keyframes"] for seg in self.segments]
                                 + [self._local_keyframes()]):
            s, R, t = frames[k]
            for i, ts, T in part:
                G = np.eye(4)
                G[:3, :3] = R @ T[:3, :3]
                G[:3, 3] = s * (R @ T[:3, 3]) + t
                out.append((i, ts, G))
        return sorted(out, key=lambda r: r[0])

    def reference_keyframe(self) -> Optional[Tuple[int, np.ndarray]]:
        """The keyframe the last frame was tracked against: (its id, its camera-to-world pose
        now), or None before the map starts or while LOST. Something placed from that frame
        can be stored relative to it and follow it when the map moves (loop closures)."""
        with self.map.lock:
            if self.state != TrackingState.TRACKING:
                return None
            ref = self.tracker.reference or self.last_kf
            if ref is None:
                return None
            T_wc = inv_T(self.map.resolved_pose(ref.id))
        return ref.id, self._in_first_map(T_wc)

    def _local_keyframe_poses(self) -> Dict[int, np.ndarray]:
        with self.map.lock:
            return {k: inv_T(self.map.resolved_pose(k)) for k in list(self.map.keyframes)}

    def keyframe_poses(self) -> Dict[int, np.ndarray]:
        """Every keyframe's id -> its camera-to-world pose now (keyframes culled since then
        resolve to the pose they would have had); with several maps, those of all of them
        (their ids never repeat) in the first map's frame."""
        current = self._local_keyframe_poses()
        if not self.segments:
            return current
        out = {}  # type: Dict[int, np.ndarray]
        for k, seg in enumerate(self.segments):
            for i, T in seg["keyframe_poses"].items():
                out[i] = self._in_first_map(T, k)
        for i, T in current.items():
            out[i] = self._in_first_map(T)
        return out

    def map_points(self) -> np.ndarray:
        with self.map.lock:
            current = self.map.alive_positions()
        if not self.segments:
            return current
        parts = [seg["points"] for seg in self.segments] + [current]
        return np.concatenate([s * (P @ R.T) + t
                               for (s, R, t), P in zip(self._map_frames(), parts)], axis=0)

    def status(self) -> SlamStatus:
        """Where the run stands now (after the last frame processed)."""
        mp = self.map
        with mp.lock:
            tracking = self.state == TrackingState.TRACKING
            return SlamStatus(
                state=self.state,
                tracked_points=int(self.tracker.n_inliers) if tracking else 0,
                keyframes=len(mp.good_keyframes()), map_points=mp.n_alive(),
                loop_closures=len(mp.loops), frames=self.n_frames, init_frame=self.init_frame,
                relocalisations=tuple(self.relocalisations), resets=tuple(self.resets),
                loop_pairs=tuple((mp.keyframes[a].frame_index, mp.keyframes[b].frame_index)
                                 for a, b in mp.loops),
                bundle_adjustments=self.mapper.n_ba)

    def state_history(self) -> List[str]:
        """The state after each frame processed, in order ("INITIALISING", "TRACKING",
        "LOST")."""
        return list(self.states)


def _floor_near_join(points: np.ndarray, poses_wc, params, last: bool
                     ) -> Optional[Tuple[float, np.ndarray]]:
    """The floor where two maps meet, in the map's units: under the last keyframes of the map
    that was lost (``last``) or the first ones of the map that took over (the floor near the
    turn, where the two must agree; the whole map's floor when there is none there), as (the
    cameras' median height above it, its upward normal). None without ``camera_height_m`` or
    without a floor."""
    if not getattr(params, "camera_height_m", None) or len(poses_wc) < 2 or len(points) == 0:
        return None
    from rescue_vslam.survivors.ground import fit_ground_plane  # (no import cycle: numpy only)
    near = poses_wc[-JOIN_KEYFRAMES:] if last else poses_wc[:JOIN_KEYFRAMES]
    for poses in (near, poses_wc):
        if len(poses) < 2:
            continue
        plane = fit_ground_plane(points, poses, rng=0)
        if plane is None:
            continue
        h = float(np.median(plane.height(np.array([T[:3, 3] for T in poses]))))
        if h > 0:
            return h, np.asarray(plane.normal, dtype=np.float64)
    return None


def _cruise_speed(trajectory: List[Tuple[int, float, np.ndarray]]) -> float:
    """The 90th percentile of a trajectory's speeds between consecutive frames, in that
    map's units per second (0 without any): how fast the camera goes when it moves. Per
    second, not per frame: a live camera's frames come at uneven intervals (seen: slam_node
    under load, half the frames of one stretch dropped, chained the next map 2x short)."""
    speeds = [float(np.linalg.norm(b[2][:3, 3] - a[2][:3, 3])) / (b[1] - a[1])
              for a, b in zip(trajectory, trajectory[1:]) if b[0] - a[0] == 1 and b[1] > a[1]]
    return float(np.percentile(speeds, 90)) if speeds else 0.0
