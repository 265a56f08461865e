"""When to make a keyframe: translation (relative to the scene's median depth) or rotation
since the last keyframe above a threshold (and, on a revisit, since the reference keyframe
too), too few of the reference keyframe's points still
tracked, or too many frames since the last keyframe; but, once the map is past its first
keyframes, not sooner than ``kf_min_frames`` after the last one unless the track is weak."""

from typing import Optional, Tuple

import numpy as np

from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import camera_centre, rotation_angle_deg
from rescue_vslam.slam.map import KeyFrame, Map


class KeyframePolicy:
    def __init__(self, params) -> None:
        self.p = params
        self.last_depth = 1.0

    def on_new_keyframe(self, kf: KeyFrame, mp: Map) -> None:
        self.last_depth = mp.median_depth(kf)

    def reasons(self, frame: Frame, last_kf: KeyFrame, reference: Optional[KeyFrame], mp: Map,
                n_tracked: int, mapper_idle: bool, queued: int = 0) -> list:
        """Why ``frame`` should become a keyframe (empty list: it should not)."""
        p = self.p
        out = []
        trans, rot = view_change(frame, last_kf)
        if reference is not None and reference is not last_kf and not reference.bad:
            # a place seen before (a revisit, a way back): the view is new only if it is far
            # from the keyframe tracking leans on as well, else every revisit makes keyframes
            # that culling then drops (measured: one every 2.3 frames on the looped clip)
            trans_ref, rot_ref = view_change(frame, reference)
            trans, rot = min(trans, trans_ref), min(rot, rot_ref)
        if trans > p.kf_max_translation * max(self.last_depth, 1e-6):
            out.append("translation")
        if rot > p.kf_max_rotation_deg:
            out.append("rotation")
        if reference is not None:
            pids = reference.valid_points()
            pids = pids[mp.alive[pids]]
            # as ORB-SLAM: the reference's points seen by 3 keyframes (2 while the map has 2)
            min_obs = 3 if len(mp.keyframes) > 2 else 2
            n_ref = int(sum(1 for pid in pids if len(mp.obs[pid]) >= min_obs))
            if n_ref > 0 and n_tracked < p.kf_min_tracked_ratio * n_ref:
                out.append("tracked_ratio")
        if frame.index - last_kf.frame_index >= p.kf_max_frames:
            out.append("max_frames")
        if not out:
            return out
        gap = frame.index - last_kf.frame_index
        if gap < 1:
            return []
        weak = n_tracked < 2 * p.min_tracked_points
        if gap < p.kf_min_frames and not weak and len(mp.keyframes) >= p.kf_min_frames_from:
            return []
        if not mapper_idle and gap < p.kf_max_frames:
            # the local-mapping thread is busy: queue at most two keyframes (BA runs for the
            # newest only), and only for a weak track or a view that changed (tracked ratio,
            # rotation); weak = under twice the points at which the frame counts as lost
            if weak:
                return out  # the system then waits for local mapping rather than get lost
            if queued >= 2 or ("tracked_ratio" not in out and "rotation" not in out):
                return []
        return out


def view_change(frame: Frame, kf: KeyFrame) -> Tuple[float, float]:
    """How far ``frame``'s camera is from ``kf``'s: the distance of their centres and the
    angle of their relative rotation (degrees)."""
    T_rel = frame.T_cw @ np.linalg.inv(kf.T_cw)
    trans = float(np.linalg.norm(camera_centre(frame.T_cw) - camera_centre(kf.T_cw)))
    return trans, rotation_angle_deg(T_rel[:3, :3])
