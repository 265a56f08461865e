"""Loop closing on a rendered circle that comes back to its start."""

import numpy as np
import pytest

from slam_helpers import run_system, trajectory_ate

FEATURES = 1200


@pytest.fixture(scope="module")
def loop_runs(loop_seq, synthetic_camera):
    with_lc = run_system(loop_seq, synthetic_camera, orb_features=FEATURES)
    return with_lc


def _return_frame(poses):
    """First frame after the half-way point that is back within 0.5 m of the start."""
    d = np.linalg.norm(poses[:, :3, 3] - poses[0, :3, 3], axis=1)
    half = len(poses) // 2
    return half + int(np.argmax(d[half:] < 0.5))


def test_loop_detected_where_it_closes(loop_runs, loop_seq):
    system = loop_runs
    assert system.status().loop_closures >= 1
    cur, old = system.status().loop_pairs[0]  # frames of the two keyframes
    back = _return_frame(loop_seq.poses)
    assert back - 5 <= cur <= len(loop_seq.poses) - 1
    # the matched keyframe is near the start of the circle, in space
    gap = np.linalg.norm(loop_seq.poses[cur, :3, 3] - loop_seq.poses[old, :3, 3])
    assert gap < 1.5
    assert old < 0.3 * len(loop_seq.poses)
    assert len(system.trajectory()) >= 0.9 * len(loop_seq.poses)


def test_drift_lower_with_loop_closure(loop_runs, loop_seq, synthetic_camera):
    without = run_system(loop_seq, synthetic_camera, orb_features=FEATURES, loop_closure=False)
    assert without.status().loop_closures == 0
    ate_with, _ = trajectory_ate(loop_runs, loop_seq.poses)
    ate_without, _ = trajectory_ate(without, loop_seq.poses)
    print("loop ATE with closure %.4f, without %.4f" % (ate_with.rmse, ate_without.rmse))
    assert ate_with.rmse < 0.9 * ate_without.rmse


def _off_so3(T):
    R = T[:3, :3]
    return float(np.abs(R @ R.T - np.eye(3)).max())


def test_poses_stay_rigid_motions_over_a_long_run(loop_runs):
    """Every frame's and keyframe's rotation stays a rotation over the 110 frames of the loop
    (a loop closure among them). Chaining poses through the constant-velocity model once let
    the rotation block's scale drift geometrically from rounding (1e-16 to 1e-2 in 40 KITTI
    frames), which put camera centres metres off while every projection stayed right."""
    system = loop_runs
    worst_frame = max(_off_so3(T) for _, _, T in system.trajectory())
    worst_kf = max(_off_so3(T) for _, _, T in system.keyframe_trajectory())
    assert worst_frame < 1e-9 and worst_kf < 1e-9, (worst_frame, worst_kf)
