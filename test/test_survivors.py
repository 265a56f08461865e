"""Survivors on the map (DESIGN §6), the ROS-free library: the ground plane and the metric
scale, the foot point of a person, the survivor tracker, survivors.csv.

Synthetic scenes: a "gravity" frame with y down and the floor at y = h below cameras that walk
at y = 0, pitched a little; the SLAM world is that frame moved by a random rigid transform, so
no test relies on the world's axes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.survivors import (GroundPlane, ScaleKeeper, camera_height, down_axis,
                                    fit_ground_plane, metric_scale)
from rescue_vslam.survivors.ground import angle_deg

SETTINGS = dict(max_examples=25, deadline=None)


# -- geometry helpers ------------------------------------------------------------------------
def rot_x(deg):
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def rot_y(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rot_z(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def random_rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def make_T(R, t):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def apply(G, points):
    return np.asarray(points) @ G[:3, :3].T + G[:3, 3]


UP_G = np.array([0.0, -1.0, 0.0])           # up in the gravity frame (y down)


def camera_pose_g(x, z, yaw, pitch, y=0.0):
    """Camera-to-gravity-frame pose: a camera at (x, y, z) turned by yaw about the vertical,
    pitched down by ``pitch`` degrees (+y of the camera stays roughly down)."""
    return make_T(rot_y(yaw) @ rot_x(-pitch), [x, y, z])


def room_scene(rng, h, n_floor=600, outlier_frac=0.4, noise=0.0, walls_only=False,
               pitch_max=5.0, tilt=0.0):
    """(points, poses, G): map points and camera-to-world poses in world units, and the
    gravity->world transform. Cameras at height h above the floor (y = h in the gravity frame),
    ``tilt`` degrees between the cameras' mean down and the floor's normal (the robot pitched);
    outliers (walls and furniture) all stand above the floor."""
    n_cam = 12
    path = np.stack([np.linspace(-3 * h, 3 * h, n_cam), np.linspace(0, 4 * h, n_cam)], axis=1)
    poses_g = [camera_pose_g(x, z, rng.uniform(-40, 40), tilt + rng.uniform(-pitch_max, pitch_max))
               for x, z in path]
    if walls_only:
        n_floor, n_out = 0, n_floor
    else:
        n_out = int(round(n_floor * outlier_frac / (1 - outlier_frac)))
    floor = np.stack([rng.uniform(-8 * h, 8 * h, n_floor),
                      h + rng.normal(0, noise, n_floor) if noise else np.full(n_floor, h),
                      rng.uniform(-4 * h, 8 * h, n_floor)], axis=1)
    n_wall = n_out if walls_only else n_out // 2
    n_furn = n_out - n_wall
    side = rng.integers(0, 4, n_wall)
    along = rng.uniform(-8 * h, 8 * h, n_wall)
    height = h - rng.uniform(0.1 * h if not walls_only else 0.0, 2.5 * h, n_wall)
    wall = np.where(side[:, None] == 0, np.stack([np.full(n_wall, -8 * h), height, along], 1),
                    np.where(side[:, None] == 1,
                             np.stack([np.full(n_wall, 8 * h), height, along], 1),
                             np.where(side[:, None] == 2,
                                      np.stack([along, height, np.full(n_wall, -4 * h)], 1),
                                      np.stack([along, height, np.full(n_wall, 8 * h)], 1))))
    centres = rng.uniform([-7 * h, -3 * h], [7 * h, 7 * h], size=(6, 2))
    k = rng.integers(0, 6, n_furn)
    furn = np.stack([centres[k, 0] + rng.uniform(-0.5 * h, 0.5 * h, n_furn),
                     h - rng.uniform(0.15 * h, 0.9 * h, 6)[k],
                     centres[k, 1] + rng.uniform(-0.5 * h, 0.5 * h, n_furn)], axis=1)
    pts_g = np.concatenate([floor, wall, furn])
    G = make_T(random_rotation(rng), rng.uniform(-5, 5, 3) * h)
    poses = np.array([G @ T for T in poses_g])
    return apply(G, pts_g), poses, G


def true_plane(G, h):
    n = G[:3, :3] @ UP_G
    on_floor = apply(G, np.array([0.0, h, 0.0]))
    return n, -float(n @ on_floor)


# -- ground plane ----------------------------------------------------------------------------
@settings(**SETTINGS)
@given(seed=st.integers(0, 2 ** 31 - 1), h=st.floats(0.3, 5.0), tilt=st.floats(-15, 15))
def test_ransac_recovers_plane_with_40pc_outliers(seed, h, tilt):
    rng = np.random.default_rng(seed)
    points, poses, G = room_scene(rng, h, noise=0.01 * h, tilt=tilt)
    plane = fit_ground_plane(points, poses, rng=seed)
    assert plane is not None
    n_true, _ = true_plane(G, h)
    assert angle_deg(plane.normal, n_true) < 1.0
    assert abs(np.linalg.norm(plane.normal) - 1) < 1e-12
    assert plane.normal @ down_axis(poses) < 0                  # points up
    heights = [camera_height(plane, T[:3, 3]) for T in poses]
    assert np.allclose(heights, h, rtol=0.02)
    # (tilted 15 degrees, the floor 8 h away rises above the cameras: not a candidate)
    assert plane.inliers >= 0.5 * 600 and 0 < plane.inlier_ratio <= 1


def test_ransac_is_deterministic_with_a_seed():
    rng = np.random.default_rng(3)
    points, poses, _ = room_scene(rng, 1.0, noise=0.01)
    a = fit_ground_plane(points, poses, rng=7)
    b = fit_ground_plane(points, poses, rng=np.random.default_rng(7))
    assert np.array_equal(a.normal, b.normal) and a.offset == b.offset


@pytest.mark.parametrize("seed", range(6))
def test_wall_only_map_has_no_ground(seed):
    rng = np.random.default_rng(seed)
    points, poses, _ = room_scene(rng, 1.5, n_floor=800, walls_only=True)
    assert fit_ground_plane(points, poses, rng=seed) is None


def test_not_enough_support():
    rng = np.random.default_rng(0)
    points, poses, _ = room_scene(rng, 1.0)
    assert fit_ground_plane(points[:10], poses) is None         # too few points
    assert fit_ground_plane(np.zeros((0, 3)), poses) is None
    # only points above the cameras: nothing is below them
    up = -down_axis(poses)
    assert fit_ground_plane(poses[:, :3, 3][None].repeat(50, 0).reshape(-1, 3)
                            + up * 2 + rng.normal(0, 1, (600, 3)), poses) is None


def test_ground_plane_rejects_a_steep_slope():
    rng = np.random.default_rng(1)
    # the floor tilted 40 degrees from the cameras' down axis: not a ground
    points, poses, _ = room_scene(rng, 1.0, outlier_frac=0.0, tilt=40, pitch_max=0)
    assert fit_ground_plane(points, poses, rng=1) is None
    assert fit_ground_plane(points, poses, rng=1, max_tilt_deg=50) is not None


def test_ransac_prefers_the_floor_to_a_big_table_top():
    rng = np.random.default_rng(5)
    h = 1.2
    points, poses, G = room_scene(rng, h, n_floor=300, outlier_frac=0.0)
    table = np.stack([rng.uniform(-6, 6, 400), np.full(400, 0.5 * h), rng.uniform(0, 6, 400)], 1)
    plane = fit_ground_plane(np.concatenate([points, apply(G, table)]), poses, rng=5)
    assert plane is not None
    assert abs(camera_height(plane, poses[0, :3, 3]) - h) < 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_metric_scale_exact_without_noise_and_2pc_with(seed):
    rng = np.random.default_rng(seed)
    h_map = rng.uniform(0.2, 3.0)
    points, poses, _ = room_scene(rng, h_map)
    plane = fit_ground_plane(points, poses, rng=seed)
    s = metric_scale(plane, poses[:, :3, 3], 1.65)
    assert s == pytest.approx(1.65 / h_map, rel=1e-9)
    points, poses, _ = room_scene(rng, h_map, noise=0.01 * h_map)
    plane = fit_ground_plane(points, poses, rng=seed)
    assert metric_scale(plane, poses[:, :3, 3], 1.65) == pytest.approx(1.65 / h_map, rel=0.02)


def test_metric_scale_needs_cameras_above():
    plane = GroundPlane([0, -1, 0], 1.0)                        # y = 1, up = -y
    assert camera_height(plane, [0, 0, 0]) == pytest.approx(1.0)
    assert metric_scale(plane, [[0, 0, 0], [1, 0.5, 0], [2, -0.5, 0]], 2.0) == pytest.approx(2.0)
    with pytest.raises(ValueError):
        metric_scale(plane, [[0, 2, 0]], 1.65)


def test_ground_plane_helpers():
    plane = GroundPlane([0, -2, 0], 2.0, 10, 0.5)              # normalised: y = 1
    assert np.allclose(plane.normal, [0, -1, 0]) and plane.offset == pytest.approx(1.0)
    assert plane.height(np.array([3, 0, 4])) == pytest.approx(1.0)
    assert np.allclose(plane.project(np.array([[3, 0, 4], [0, 5, 0]])), [[3, 1, 4], [0, 1, 0]])
    assert plane.scaled(2).height(np.array([0, 0, 0])) == pytest.approx(2.0)
    with pytest.raises(ValueError):
        GroundPlane([0, 0, 0], 1)


# -- ScaleKeeper -----------------------------------------------------------------------------
def metric_snapshot(rng, h_m, noise=0.01):
    points, poses, _ = room_scene(rng, h_m, n_floor=300, noise=noise * h_m)
    return points, poses


def scaled_snapshot(points, poses, factor):
    poses = poses.copy()
    poses[:, :3, 3] *= factor
    return points * factor, poses


def test_scale_keeper_follows_drift_and_rejects_a_wild_estimate():
    rng = np.random.default_rng(11)
    h_m = 1.65
    keeper = ScaleKeeper(h_m, window=5, max_step=0.05, rng=0)
    applied = 1.0                             # the map as the SLAM keeps it = raw x applied
    errors, corrections = [], []
    for k in range(60):
        raw_per_metre = 0.4 * (1 + 0.004 * k)  # monocular drift: 24 % over the run
        points, poses = metric_snapshot(rng, h_m)
        factor = raw_per_metre * applied
        if k == 40:
            factor *= 3.0                      # one wild estimate (a bad plane / bad map)
        c = keeper.update(*scaled_snapshot(points, poses, factor))
        corrections.append(c)
        applied *= c
        errors.append(applied * raw_per_metre - 1.0)   # 0: the map is metric
    assert keeper.initialised
    assert abs(corrections[2] - 1 / 0.4) < 0.1 / 0.4           # the unbounded first one
    assert all(1 / 1.05 - 1e-12 <= c <= 1.05 + 1e-12 for c in corrections[3:])
    assert max(abs(e) for e in errors[5:]) < 0.02
    assert keeper.scale == pytest.approx(applied)


def test_scale_keeper_without_plane_changes_nothing():
    rng = np.random.default_rng(2)
    keeper = ScaleKeeper(1.0)
    points, poses, _ = room_scene(rng, 1.0, walls_only=True)
    assert keeper.update(points, poses) == 1.0 and keeper.last_plane is None
    assert keeper.scale == 1.0 and not keeper.initialised
    with pytest.raises(ValueError):
        ScaleKeeper(0.0)


