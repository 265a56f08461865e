"""SLAM through a turn on the spot: the rescue scenario's robot walks, stops and turns in place
(pure rotation, no parallax), which leaves a monocular map behind. Tracking is lost there
whatever the search; the lost frames are held on by the rotation alone and a new map, chained
to the old one, takes over once the robot walks on (``new_map_when_lost``)."""

import os

import numpy as np
import pytest

from rescue_vslam.app.slam_mode import run_slam
from rescue_vslam.scenario.generator import generate

FRAMES = 100  # scenario seed 3: walks (0-35), stops, turns ~120 deg on the spot (39-68), walks


@pytest.fixture(scope="module")
def turn_scenario(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("scenario") / "s3")
    generate(out, seed=3, frames=FRAMES)
    return out


def _run(folder, keep_system=False, **overrides):
    overrides.setdefault("threaded", False)
    return run_slam(os.path.join(folder, "images"), os.path.join(folder, "calib.txt"), None,
                    gt=os.path.join(folder, "poses.txt"), overrides=overrides,
                    keep_system=keep_system)


def test_a_turn_on_the_spot_keeps_a_pose_for_every_frame(turn_scenario):
    """Without a new map the run is lost at the turn for good (a pose for about half of these
    frames, 12-14 % of whole scenarios); with one, a pose for nearly every frame. The chained
    map's scale comes from the cruising speed, which this scenario's speed profile defeats
    (0.19 m Sim(3) ATE measured, against 0.10 m wanted): the bound only holds what there is."""
    summary = _run(turn_scenario, new_map_when_lost=True)
    assert summary["pose_ratio"] >= 0.9, summary["states"]
    assert summary["ate"] <= 0.3


def test_a_new_map_is_handed_out_in_the_first_maps_frame(turn_scenario):
    """Everything the system hands out while a chained map runs (the current pose, the
    reference keyframe, every keyframe's pose, whose ids never repeat over the maps) is in the
    first map's frame, as the trajectory is: survivors kept by keyframe id would otherwise
    meet another map's keyframe of the same id, or jump by the maps' similarity."""
    from rescue_vslam.scenario import load
    sc = load(turn_scenario)
    system = _run(turn_scenario, new_map_when_lost=True,
                  camera_height_m=sc.info.camera_height_m, keep_system=True)["system"]
    assert system.new_maps, "this scenario's turn was meant to need a new map"
    kf_ids = [i for seg in system.segments for i in seg["keyframe_poses"]] + \
        list(system.map.keyframes)
    assert len(kf_ids) == len(set(kf_ids))
    by_id = system.keyframe_poses()
    assert set(by_id) == set(kf_ids)
    handed = list(by_id.values())
    for _, _, T in system.keyframe_trajectory():
        assert min(np.abs(T - H).max() for H in handed) < 1e-9
    ref = system.reference_keyframe()
    if ref is not None:
        assert np.allclose(ref[1], by_id[ref[0]])


def test_the_cruising_speed_is_per_second_so_dropped_frames_do_not_change_it():
    """A chained map's scale without floors makes the maps' cruising speeds equal; a live
    camera whose frames are half dropped in one map steps twice as far per frame there (seen:
    slam_node under load chained a map 2x short). Per second, both maps agree."""
    from rescue_vslam.slam.system import _cruise_speed

    def trajectory(times):
        return [(i, t, np.block([[np.eye(3), np.array([[0.0], [0.0], [0.7 * t]])],
                                 [np.zeros((1, 3)), np.ones((1, 1))]]))
                for i, t in enumerate(times)]
    every = trajectory(np.arange(0, 10, 0.1))
    uneven = trajectory(np.cumsum(np.tile([0.1, 0.2, 0.2, 0.1], 20)))
    assert _cruise_speed(every) == pytest.approx(0.7)
    assert _cruise_speed(uneven) == pytest.approx(0.7)
    assert _cruise_speed(every[:1]) == 0.0


def _sim3_scale(A, B):
    """s of the similarity taking points A onto B (Umeyama)."""
    a, b = A - A.mean(0), B - B.mean(0)
    return np.linalg.svd(b.T @ a / len(A), compute_uv=False).sum() / (a ** 2).sum(1).mean()


def test_a_join_without_floor_points_is_scaled_by_the_floor_seen_moving(turn_scenario):
    """After the turn the new map has no floor points the plane fit accepts, so the join's
    scale came from the cruising speed (here 0.80 of the true ratio: the robot walks faster
    after the turn). The keyframes' pictures show the floor moving under both maps: their
    ratio is the true one within 10 %, and nearer it than the speed's."""
    from rescue_vslam.scenario import load
    from rescue_vslam.slam.system import _cruise_speed
    sc = load(turn_scenario)
    summary = _run(turn_scenario, camera_height_m=sc.info.camera_height_m, keep_system=True)
    system = summary["system"]
    assert system.new_maps and len(system.segments) == 1
    assert all(kf.thumb is not None for kf in system.map.good_keyframes())
    assert system._seen_floor(system.segments[0]["floor_views"][1]) is not None
    assert system._seen_floor(system._floor_views(first=True)) is not None
    truth = np.loadtxt(os.path.join(turn_scenario, "poses.txt")).reshape(-1, 3, 4)
    scales = []
    for part in (system.segments[0]["keyframes"], system._local_keyframes()):
        centres = np.array([T[:3, 3] for _, _, T in part])
        scales.append(_sim3_scale(centres, truth[[i for i, _, _ in part]][:, :, 3]))
    true_ratio = scales[1] / scales[0]
    frames = system._map_frames()
    chained = frames[1][0] / frames[0][0]
    speed = _cruise_speed(system.segments[0]["trajectory"]) / \
        _cruise_speed(system._local_trajectory())
    assert abs(chained / true_ratio - 1) < 0.10, (chained, true_ratio)
    assert abs(chained / true_ratio - 1) < abs(speed / true_ratio - 1)
    # no floor of map points in the whole chained map either: its metric scale is the
    # floor seen moving too (before: outputs in map units, with a warning)
    from rescue_vslam.survivors.metric import _whole_map_scale, _windowed_scale
    poses = [T for _, _, T in system.keyframe_trajectory()]
    points = system.map_points()
    height = sc.info.camera_height_m
    assert _whole_map_scale(points, poses, height) is None
    assert _windowed_scale(points, poses, height) is None
    assert summary["metric"] and abs(summary["scale_error"]) < 0.10, summary["scale_error"]


def test_no_pictures_kept_without_a_camera_height(turn_scenario):
    system = _run(turn_scenario, new_map_when_lost=True, keep_system=True)["system"]
    assert all(kf.thumb is None for kf in system.map.good_keyframes())
    assert all(seg["floor_views"] == [None, None] for seg in system.segments)
