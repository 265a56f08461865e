"""The evaluation set's worst cases (docs/experiments.md, "The evaluation set"), kept as
regression tests on short parts of them, rendered here (indoor: ~10 ms a frame) and run
through the ./rescue slam code path single-threaded (deterministic). Each asserts what the
SLAM does now with a margin, so a regression fails and an improvement passes: where it
initialises, how long it holds through a turn on the spot (the failure that loses these
sequences for good), and the ATE of what it kept."""

import os

import pytest

from bench import evalset_bench as eb
from bench.evalset import sequences as sq


def _run_part(tmp_path, name: str, first: int, frames: int):
    from rescue_vslam.app.slam_mode import run_slam
    from rescue_vslam.slam.evaluation import read_kitti_poses
    out = str(tmp_path / name)
    info = sq.write_sequence(sq.entry(name), out, frames=frames, first=first)
    r = run_slam(os.path.join(out, "image_l"), os.path.join(out, "calib.txt"), out_dir=None,
                 gt=os.path.join(out, "poses.txt"), fps=info["fps"], keep_system=True,
                 overrides={"threaded": False})
    system = r.pop("system")
    poses = {i: T for i, _, T in system.trajectory()}
    s = eb.score(poses, read_kitti_poses(os.path.join(out, "poses.txt")), r["frames"])
    return r, s, eb._lost_frames(r["frames"], poses)


def test_room_route_holds_into_its_first_turn_on_the_spot(tmp_path):
    """indoor_r2_room, frames 0-64: walks 1.5 m, stops and turns on the spot from frame 45.
    The whole sequence: initialised at frame 9, lost at 55 for good (22 % pose). Here: 46 of
    65 frames (71 %), ATE 0.2-0.3 % of the 1.3 m walked."""
    r, s, lost = _run_part(tmp_path, "indoor_r2_room", 0, 65)
    assert r["init_frame"] is not None and r["init_frame"] <= 15, lost
    assert s["pose_pct"] >= 60.0, lost
    assert s["ate_pct"] <= 2.0, s


def test_a_slow_walk_ahead_in_a_room_initialises_at_last(tmp_path):
    """indoor_r1_room, frames 0-55: walks 1.2 m slowly (0.46 m/s) straight ahead, stops and
    turns on the spot from frame 40. The late initialisation of the set's indoor runs: no
    map while walking ahead (too little parallax), one only as the turn starts (frames
    40-55 have a pose, 29 %), lost again at 56 (6 % of the whole sequence). Here: that it
    initialises at all within these frames."""
    r, s, lost = _run_part(tmp_path, "indoor_r1_room", 0, 56)
    assert r["init_frame"] is not None and r["init_frame"] <= 55, lost
    assert s["pose_pct"] >= 15.0, lost
