"""Survivors on the map (docs/interfaces.md §6), the ROS-free library: the ground plane and the metric
scale, the foot point of a person, the survivor tracker, survivors.csv.

Synthetic scenes: a "gravity" frame with y down and the floor at y = h below cameras that walk
at y = 0, pitched a little; the SLAM world is that frame moved by a random rigid transform, so
no test relies on the world's axes."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.survivors import (GROUND, MAP_POINTS, SURVIVORS_HEADER, GroundPlane,
                                    ScaleKeeper, Sighting, Survivor, SurvivorTracker,
                                    camera_height, down_axis, feet_visible, fit_ground_plane,
                                    ground_point, metric_scale, place_person,
                                    read_survivors_csv, write_survivors_csv)
from rescue_vslam.survivors.ground import angle_deg
from rescue_vslam.survivors.tracker import weighted_median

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


def test_a_tilted_layer_running_up_to_the_cameras_is_no_floor():
    # seen in a live run: a layer tilted 16 degrees whose plane passes 0.0004 units under the
    # cameras was taken for the floor, and the next map was chained 450x too large
    rng = np.random.default_rng(4)
    poses = np.array([camera_pose_g(x, 0.0, 0.0, 0.0) for x in np.linspace(-1.0, 1.0, 8)])
    along, ahead = rng.uniform(-3, 3, 800), rng.uniform(0.5, 3.0, 800)
    slope = math.tan(math.radians(16))
    for through in (0.0, 0.6):          # the layer's height under the cameras
        points = np.stack([along, through + ahead * slope, ahead], axis=1)
        plane = fit_ground_plane(points, poses, rng=0)
        if through == 0.0:
            assert plane is None
        else:                           # the same slope well under the cameras: a floor
            assert plane is not None
            expected = 0.6 * math.cos(math.radians(16))     # along the layer's normal
            assert np.allclose([camera_height(plane, T[:3, 3]) for T in poses], expected,
                               atol=0.01)


def test_ransac_prefers_the_floor_to_a_big_table_top():
    rng = np.random.default_rng(5)
    h = 1.2
    points, poses, G = room_scene(rng, h, n_floor=300, outlier_frac=0.0)
    table = np.stack([rng.uniform(-6, 6, 400), np.full(400, 0.5 * h), rng.uniform(0, 6, 400)], 1)
    plane = fit_ground_plane(np.concatenate([points, apply(G, table)]), poses, rng=5)
    assert plane is not None
    assert abs(camera_height(plane, poses[0, :3, 3]) - h) < 1e-9


def walled_corridor(rng, h, n_floor, n_wall, noise):
    """A corridor 3 h wide: cameras walking down its middle, floor points and wall points
    (each wall from the floor up to 2.5 h); (points, poses, G)."""
    n_cam = 15
    zs = np.linspace(0.0, 12 * h, n_cam)
    poses_g = [camera_pose_g(rng.normal(0, 0.1 * h), z, rng.uniform(-20, 20), rng.uniform(-4, 4))
               for z in zs]
    floor = np.stack([rng.uniform(-1.5 * h, 1.5 * h, n_floor), h + rng.normal(0, noise, n_floor),
                      rng.uniform(0, 14 * h, n_floor)], 1)
    side = np.where(rng.random(n_wall) < 0.5, -1.5 * h, 1.5 * h)
    wall = np.stack([side + rng.normal(0, noise, n_wall), h - rng.uniform(0, 2.5 * h, n_wall),
                     rng.uniform(0, 14 * h, n_wall)], 1)
    G = make_T(random_rotation(rng), rng.uniform(-5, 5, 3) * h)
    return apply(G, np.concatenate([floor, wall])), np.array([G @ T for T in poses_g]), G


@pytest.mark.parametrize("seed", range(8))
def test_a_wall_dominated_map_still_has_its_floor(seed):
    # a low camera in a corridor: 9 of 10 points below the cameras are on the walls (the
    # rescue scenario's maps look like this); the floor is still the deepest dense layer
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.3, 3.0)
    points, poses, G = walled_corridor(rng, h, 200, 1800, 0.01 * h)
    plane = fit_ground_plane(points, poses, rng=seed)
    assert plane is not None
    assert angle_deg(plane.normal, G[:3, :3] @ UP_G) < 2.0
    assert np.median([camera_height(plane, T[:3, 3]) for T in poses]) == pytest.approx(h, rel=0.02)


@pytest.mark.parametrize("seed", range(5))
def test_a_map_with_mild_scale_drift_gives_the_median_height(seed):
    # monocular scale drift: along the path the floor lies 0.95 h ... 1.05 h under the cameras
    # (in map units); the plane gives the cameras' median height
    rng = np.random.default_rng(seed)
    h, n_cam = rng.uniform(0.3, 3.0), 20
    local = h * np.linspace(0.95, 1.05, n_cam)
    xs = np.linspace(0.0, 20 * h, n_cam)
    poses = np.array([camera_pose_g(x, 0.0, rng.uniform(-10, 10), rng.uniform(-3, 3)) for x in xs])
    floor, wall = [], []
    for x, hk in zip(xs, local):
        m = 60
        floor.append(np.stack([x + rng.uniform(-0.5, 0.5, m) * h, hk + rng.normal(0, 0.01 * hk, m),
                               rng.uniform(0.5, 3.0, m) * h], 1))
        wall.append(np.stack([x + rng.uniform(-0.5, 0.5, m) * h, hk - rng.uniform(0, 2.5 * hk, m),
                              np.full(m, 3.0 * h)], 1))
    G = make_T(random_rotation(rng), rng.uniform(-5, 5, 3) * h)
    points = apply(G, np.concatenate(floor + wall))
    poses = np.array([G @ T for T in poses])
    plane = fit_ground_plane(points, poses, rng=seed)
    assert plane is not None
    assert angle_deg(plane.normal, G[:3, :3] @ UP_G) < 3.0
    heights = [camera_height(plane, T[:3, 3]) for T in poses]
    assert float(np.median(heights)) == pytest.approx(float(np.median(local)), rel=0.03)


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


# -- placement -------------------------------------------------------------------------------
K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
SIZE = (640, 480)


def project(K, T_wc, p):
    pc = T_wc[:3, :3].T @ (np.asarray(p) - T_wc[:3, 3])
    return np.array([K[0, 0] * pc[0] / pc[2] + K[0, 2], K[1, 1] * pc[1] / pc[2] + K[1, 2]])


def person_scene(seed, pitch=8.0, h=1.6):
    rng = np.random.default_rng(seed)
    G = make_T(random_rotation(rng), rng.uniform(-3, 3, 3))
    T_wc = G @ camera_pose_g(0.0, 0.0, rng.uniform(-180, 180), pitch)
    plane = GroundPlane(G[:3, :3] @ UP_G, 0.0)
    plane = GroundPlane(plane.normal, -float(plane.normal @ apply(G, [0.0, h, 0.0])))
    return rng, G, T_wc, plane


def box_of(K, T_wc, G, foot_g, height=1.7, half_width=0.25):
    foot = apply(G, foot_g)
    head = apply(G, np.asarray(foot_g) + [0, -height, 0])
    uf, uh = project(K, T_wc, foot), project(K, T_wc, head)
    depth = (T_wc[:3, :3].T @ (foot - T_wc[:3, 3]))[2]
    w = K[0, 0] * half_width / depth
    return (uf[0] - w, uh[1], uf[0] + w, uf[1], 0.9), foot


@pytest.mark.parametrize("seed", range(5))
def test_foot_point_on_the_ground_within_1cm(seed):
    rng, G, T_wc, plane = person_scene(seed)
    # a foot point 4..12 m in front of the camera, a little to the side, on the floor
    T_g = np.linalg.inv(G) @ T_wc
    z, x = rng.uniform(4, 12), rng.uniform(-1.5, 1.5)
    foot_g = T_g[:3, 3] + z * (T_g[:3, :3] @ [0, 0, 1]) + x * (T_g[:3, :3] @ [1, 0, 0])
    foot_g[1] = 1.6
    box, foot = box_of(K, T_wc, G, foot_g)
    assert feet_visible(box, SIZE[1])
    got = place_person(box, K, T_wc, plane, image_size=SIZE)
    assert got is not None and got.method == GROUND
    assert np.linalg.norm(got.position - foot) < 0.01
    assert got.range == pytest.approx(np.linalg.norm(foot - T_wc[:3, 3]), rel=1e-6)
    assert np.allclose(T_wc[:3, :3] @ got.camera_point + T_wc[:3, 3], got.position)


def test_foot_point_through_lens_distortion():
    cv2 = pytest.importorskip("cv2")
    _, G, T_wc, plane = person_scene(7)
    T_g = np.linalg.inv(G) @ T_wc
    foot_g = T_g[:3, 3] + 6 * (T_g[:3, :3] @ [0, 0, 1]) + 2 * (T_g[:3, :3] @ [1, 0, 0])
    foot_g[1] = 1.6
    box, foot = box_of(K, T_wc, G, foot_g)
    dist = np.array([-0.25, 0.08, 0.001, -0.0005, 0.0])
    bottom = np.array([[0.5 * (box[0] + box[2]), box[3]]])
    ray = np.linalg.solve(K, np.array([bottom[0, 0], bottom[0, 1], 1.0]))
    d_uv, _ = cv2.projectPoints(ray.reshape(1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
    du, dv = d_uv.reshape(2)
    w = 0.5 * (box[2] - box[0])
    dbox = (du - w, box[1], du + w, dv, 0.9)                    # the box the detector saw
    got = place_person(dbox, K, T_wc, plane, image_size=SIZE, dist=dist)
    assert got is not None and got.method == GROUND
    assert np.linalg.norm(got.position - foot) < 0.01
    wrong = place_person(dbox, K, T_wc, plane, image_size=SIZE)    # distortion ignored
    assert np.linalg.norm(wrong.position - foot) > 0.05


def test_foot_point_through_a_fisheye_lens():
    """An equidistant (fisheye) camera: the box the detector saw is in fisheye pixels; with
    its model named, the foot point is found; read as plumb_bob it is not."""
    cv2 = pytest.importorskip("cv2")
    _, G, T_wc, plane = person_scene(3)
    T_g = np.linalg.inv(G) @ T_wc
    foot_g = T_g[:3, 3] + 5 * (T_g[:3, :3] @ [0, 0, 1]) - 2.5 * (T_g[:3, :3] @ [1, 0, 0])
    foot_g[1] = 1.6
    box, foot = box_of(K, T_wc, G, foot_g)
    dist = np.array([0.05, -0.02, 0.004, -0.001])
    bottom = np.array([0.5 * (box[0] + box[2]), box[3]])
    ray = np.linalg.solve(K, np.array([bottom[0], bottom[1], 1.0]))
    d_uv = cv2.fisheye.distortPoints(ray[:2].reshape(1, 1, 2), K, dist).reshape(2)
    w = 0.5 * (box[2] - box[0])
    dbox = (d_uv[0] - w, box[1], d_uv[0] + w, d_uv[1], 0.9)
    got = place_person(dbox, K, T_wc, plane, image_size=SIZE, dist=dist,
                       dist_model="equidistant")
    assert got is not None and got.method == GROUND
    assert np.linalg.norm(got.position - foot) < 0.01
    wrong = place_person(dbox, K, T_wc, plane, image_size=SIZE, dist=dist)   # read as plumb_bob
    assert wrong is None or np.linalg.norm(wrong.position - foot) > 0.05


def body_points(rng, G, foot_g, n=40, half_width=0.25, height=1.7):
    """Points on a fronto-parallel patch of the person's body (a camera with no pitch)."""
    pts = np.stack([foot_g[0] + rng.uniform(-half_width, half_width, n),
                    foot_g[1] - rng.uniform(0.2, height, n), np.full(n, foot_g[2])], axis=1)
    return apply(G, pts)


def test_feet_cut_off_uses_the_map_points():
    rng = np.random.default_rng(0)
    G = make_T(random_rotation(rng), [1.0, 2.0, 3.0])
    T_wc = G @ camera_pose_g(0.0, 0.0, 0.0, 0.0)               # no pitch, looking along +z
    plane = GroundPlane(G[:3, :3] @ UP_G, 0.0)
    plane = GroundPlane(plane.normal, -float(plane.normal @ apply(G, [0.0, 1.6, 0.0])))
    foot_g = np.array([0.4, 1.6, 3.0])                          # 3 m ahead: feet below the image
    box, foot = box_of(K, T_wc, G, foot_g)
    assert box[3] > SIZE[1]
    box = (box[0], box[1], box[2], SIZE[1] - 1, box[4])        # the detector clips the box
    assert not feet_visible(box, SIZE[1])
    assert place_person(box, K, T_wc, plane, image_size=SIZE) is None      # no map points
    background = apply(G, np.stack([rng.uniform(-3, 3, 200), rng.uniform(-1, 1.6, 200),
                                    np.full(200, 9.0)], axis=1))
    stray = apply(G, [[0.4, 0.5, 1.0], [0.45, 0.6, 1.2]])       # two near outliers: no cluster
    cloud = np.concatenate([background, body_points(rng, G, foot_g), stray])
    got = place_person(box, K, T_wc, plane, map_points=cloud, image_size=SIZE)
    assert got is not None and got.method == MAP_POINTS
    assert np.linalg.norm(got.position - foot) < 0.01
    # without a plane: the centre ray at the body's depth, not dropped
    got = place_person(box, K, T_wc, None, map_points=cloud, image_size=SIZE)
    assert got.method == MAP_POINTS
    assert (T_wc[:3, :3].T @ (got.position - T_wc[:3, 3]))[2] == pytest.approx(3.0, abs=1e-6)
    # too few points in the box: None
    assert place_person(box, K, T_wc, plane, map_points=cloud[-4:], image_size=SIZE) is None


def test_feet_cut_off_with_a_pitched_camera_is_close():
    rng, G, T_wc, plane = person_scene(3, pitch=10.0)
    T_g = np.linalg.inv(G) @ T_wc
    fwd = T_g[:3, :3] @ [0, 0, 1]
    fwd[1] = 0
    fwd /= np.linalg.norm(fwd)
    foot_g = T_g[:3, 3] + 2.2 * fwd
    foot_g[1] = 1.6
    box, foot = box_of(K, T_wc, G, foot_g)
    assert box[3] > SIZE[1]
    box = (box[0], max(box[1], 0), box[2], SIZE[1] - 1, box[4])
    side = np.cross(fwd, [0, 1, 0])
    body_g = (foot_g + np.outer(rng.uniform(-0.2, 0.2, 60), side)
              + np.outer(rng.uniform(0.2, 1.7, 60), [0, -1, 0]))
    got = place_person(box, K, T_wc, plane, map_points=apply(G, body_g), image_size=SIZE)
    assert got is not None and got.method == MAP_POINTS
    assert np.linalg.norm(got.position - foot) < 0.15


def test_placement_limits():
    _, G, T_wc, plane = person_scene(4)
    T_g = np.linalg.inv(G) @ T_wc
    fwd = T_g[:3, :3] @ [0, 0, 1]
    fwd[1] = 0
    fwd /= np.linalg.norm(fwd)
    foot_g = T_g[:3, 3] + 8 * fwd
    foot_g[1] = 1.6
    box, foot = box_of(K, T_wc, G, foot_g)
    assert place_person(box, K, T_wc, plane, image_size=SIZE).method == GROUND
    assert place_person(box, K, T_wc, plane, image_size=SIZE, max_range=5.0) is None
    assert place_person(box, K, T_wc, None, image_size=SIZE) is None        # no plane, no points
    # a box whose bottom is above the horizon: the ray never meets the ground
    high = (box[0], 10.0, box[2], 60.0, 0.9)
    assert ground_point([0.5 * (high[0] + high[2]), high[3]], K, T_wc, plane) is None
    assert place_person(high, K, T_wc, plane, image_size=SIZE) is None
    # a camera below the plane meets nothing
    assert ground_point([320, 400], K, T_wc, GroundPlane(-plane.normal, -plane.offset)) is None
    # the default range is 25 camera heights
    far_g = T_g[:3, 3] + 45 * fwd
    far_g[1] = 1.6
    far_box, _ = box_of(K, T_wc, G, far_g)
    assert place_person(far_box, K, T_wc, plane, image_size=SIZE) is None
    assert place_person(far_box, K, T_wc, plane, image_size=SIZE, range_heights=30) is not None


def test_placement_sigma_grows_with_the_square_of_the_range():
    _, G, T_wc, plane = person_scene(2, pitch=0.0)
    T_g = np.linalg.inv(G) @ T_wc
    fwd = T_g[:3, :3] @ [0, 0, 1]
    sig = {}
    for d in (4.0, 8.0, 16.0):
        foot_g = T_g[:3, 3] + d * fwd
        foot_g[1] = 1.6
        box, _ = box_of(K, T_wc, G, foot_g)
        got = place_person(box, K, T_wc, plane, image_size=SIZE, pixel_sigma=2.0)
        sig[d] = got.sigma
        # one pixel of the bottom edge moves the foot by about d^2 / (f h) along the ray
        assert got.sigma == pytest.approx(2.0 * d * d / (500 * 1.6), rel=0.1)
    assert sig[16.0] / sig[8.0] == pytest.approx(4.0, rel=0.1)
    # map points: the spread of the cluster's depths, at least 5 % of the depth
    rng = np.random.default_rng(1)
    foot_g = T_g[:3, 3] + 3.0 * fwd
    foot_g[1] = 1.6
    box, _ = box_of(K, T_wc, G, foot_g)
    box = (box[0], box[1], box[2], SIZE[1] - 1, box[4])
    blurred = np.stack([foot_g[0] + rng.uniform(-0.2, 0.2, 30),
                        foot_g[1] - rng.uniform(0.2, 1.7, 30),
                        foot_g[2] + rng.normal(0, 0.4, 30)], axis=1)    # depths spread 0.4 m
    got = place_person(box, K, T_wc, plane, map_points=apply(G, blurred), image_size=SIZE)
    assert got.method == MAP_POINTS and 0.15 < got.sigma < 0.8


# -- tracker ---------------------------------------------------------------------------------
def floor_xz(x, z):
    return np.array([x, 0.0, z])


def noisy_sighting(rng, person, camera, sigma_t=0.005, sigma_r0=0.02, sigma_r=0.015, conf=0.8):
    """A foot point with the error of a ground-plane placement: along the ray it grows with
    the range (sigma_r0 + sigma_r d), across it much less (sigma_t d)."""
    d_vec = person - camera
    d_vec[1] = 0
    d = float(np.linalg.norm(d_vec))
    along = d_vec / max(d, 1e-9)
    across = np.cross(along, [0, 1, 0])
    p = (person + along * rng.normal(0, sigma_r0 + sigma_r * d)
         + across * rng.normal(0, sigma_t * d))
    return Sighting(p, conf, d)


def run(tracker, rng, people, camera, frames, p_detect=0.9, false_rate=0.3,
        area=((-20, 20), (-20, 20)), record=None):
    """people(j, f) -> position or None (out of view); camera(f) -> centre."""
    for f in frames:
        cam = camera(f)
        sightings, who = [], []
        for j in range(len(people)):
            pos = people[j](f)
            if pos is not None and rng.random() < p_detect:
                sightings.append(noisy_sighting(rng, pos, cam))
                who.append(j)
        for _ in range(rng.poisson(false_rate)):
            sightings.append(Sighting(floor_xz(rng.uniform(*area[0]), rng.uniform(*area[1])),
                                      0.3, 5.0))
            who.append(-1)
        order = rng.permutation(len(sightings))
        ids = tracker.update(f, [sightings[i] for i in order])
        if record is not None:
            for i, sid in zip(order, ids):
                if who[i] >= 0 and sid is not None:
                    record.setdefault(who[i], set()).add(sid)


def still(p):
    return lambda f: p


def test_n_people_noisy_sightings_and_false_detections():
    rng = np.random.default_rng(0)
    spots = [floor_xz(-4, 10), floor_xz(3, 12), floor_xz(0, 18), floor_xz(6, 4),
             floor_xz(-7, 3)]
    tracker = SurvivorTracker()
    record = {}
    # the camera walks from z = -15 towards and past them: each is seen far, then near
    run(tracker, rng, [still(p) for p in spots], lambda f: floor_xz(0, -15 + 0.2 * f),
        range(120), record=record)
    survivors = tracker.survivors()
    assert len(survivors) == len(spots)
    assert [s.id for s in survivors] == list(range(1, len(spots) + 1))
    for j, spot in enumerate(spots):
        assert len(record[j]) == 1                              # one id per person
        s = survivors[[x.id for x in survivors].index(next(iter(record[j])))]
        assert np.linalg.norm(s.position - spot) < 0.3
        assert not s.moving
        assert s.frames_seen > 80 and s.best_confidence == pytest.approx(0.8)


def test_ids_survive_a_gap_of_200_frames():
    rng = np.random.default_rng(1)
    spots = [floor_xz(-2, 6), floor_xz(2, 7), floor_xz(0, 11)]
    tracker = SurvivorTracker()
    before, after = {}, {}
    cam = lambda f: floor_xz(0, 0)
    run(tracker, rng, [still(p) for p in spots], cam, range(0, 50), record=before)
    # the robot turns away: 200 frames with nobody, a few false detections elsewhere
    run(tracker, rng, [lambda f: None] * 3, cam, range(50, 250), false_rate=0.2,
        area=((-20, 20), (-30, -10)))
    run(tracker, rng, [still(p) for p in spots], cam, range(250, 300), record=after)
    assert len(tracker.survivors()) == 3
    assert before == after and all(len(v) == 1 for v in before.values())
    for s in tracker.survivors():
        assert s.first_frame < 50 and s.last_frame >= 290


def test_a_walker_is_moving_a_stander_is_not():
    rng = np.random.default_rng(2)
    start = floor_xz(-3, 8)

    def walker(f):                          # walks 3 m at 1 m/s (10 fps), then stands
        return start + np.array([min(f, 30) * 0.1, 0, 0])

    tracker = SurvivorTracker()
    record = {}
    run(tracker, rng, [walker, still(floor_xz(2, 14))], lambda f: floor_xz(0, -5 + 0.1 * f),
        range(80), false_rate=0.0, record=record)
    survivors = {s.id: s for s in tracker.survivors()}
    assert len(survivors) == 2 and all(len(v) == 1 for v in record.values())
    walk, stand = survivors[next(iter(record[0]))], survivors[next(iter(record[1]))]
    assert walk.moving and not stand.moving
    assert np.linalg.norm(walk.position - walker(80)) < 0.3
    assert np.linalg.norm(stand.position - floor_xz(2, 14)) < 0.2


def test_two_people_1_5m_apart_stay_two():
    rng = np.random.default_rng(3)
    a, b = floor_xz(0, 7), floor_xz(1.5, 7)
    tracker = SurvivorTracker()
    record = {}
    run(tracker, rng, [still(a), still(b)], lambda f: floor_xz(0.1 * math.sin(f / 9.0), 0.02 * f),
        range(150), p_detect=0.8, false_rate=0.0, record=record)
    assert len(tracker.survivors()) == 2
    assert record[0] != record[1] and all(len(v) == 1 for v in record.values())
    assert not any(s.moving for s in tracker.survivors())


def test_one_person_seen_far_then_near_stays_one():
    rng = np.random.default_rng(4)
    spot = floor_xz(1.0, 32.0)
    tracker = SurvivorTracker()
    run(tracker, rng, [still(spot)], lambda f: floor_xz(0, 0.1 * f), range(300),
        false_rate=0.0)             # from 32 m (along-ray sigma 0.5 m) to 2 m (0.05 m)
    survivors = tracker.survivors()
    assert len(survivors) == 1
    assert not survivors[0].moving
    assert np.linalg.norm(survivors[0].position - spot) < 0.1


def test_single_false_detections_make_no_survivor():
    tracker = SurvivorTracker()
    tracker.update(0, [Sighting(floor_xz(3, 3), 0.9, 3.0)])
    tracker.update(1, [Sighting(floor_xz(3, 3), 0.9, 3.0)])
    assert tracker.survivors() == [] and len(tracker) == 0
    for f in range(2, 10):
        tracker.update(f, [])
    assert tracker.tracks == []                                 # the tentative one is gone
    ids = [tracker.update(f, [Sighting(floor_xz(3, 3), 0.9, 3.0)]) for f in range(10, 13)]
    assert ids == [[None], [None], [1]] and len(tracker) == 1


def test_a_sighting_sigma_widens_the_gate():
    for sigma, joins in ((1.0, True), (0.1, False)):
        tracker = SurvivorTracker()
        for f in range(3):
            tracker.update(f, [Sighting(floor_xz(0, 10), 0.9, 10.0, 0.05)])
        ids = tracker.update(3, [Sighting(floor_xz(2.5, 10), 0.9, 10.0, sigma)])
        assert ids == ([1] if joins else [None])
    # without sigma, the range: 2.5 m off is inside the gate at 40 m, not at 10 m
    for rng_m, joins in ((40.0, True), (10.0, False)):
        tracker = SurvivorTracker()
        for f in range(3):
            tracker.update(f, [Sighting(floor_xz(0, 10), 0.9, 2.0)])
        assert tracker.update(3, [Sighting(floor_xz(2.5, 10), 0.9, rng_m)]) == \
            ([1] if joins else [None])


def keyframe_run(tracker, spots, rng, frames, kf_every=10, noise=0.02):
    """Sightings made from keyframes along a path; returns {kf_id: camera-to-world pose}."""
    poses = {}
    for f in frames:
        kf = f // kf_every
        if kf not in poses:
            poses[kf] = make_T(rot_y(3.0 * kf), [0.3 * kf, 0.0, 0.5 * kf])
        sightings = [Sighting(p + rng.normal(0, noise, 3) * [1, 0, 1], 0.7, 4.0) for p in spots]
        tracker.update(f, sightings, keyframe_id=kf, keyframe_pose=poses[kf])
    return poses


def test_loop_closure_relocate_moves_tracks_with_their_keyframes():
    rng = np.random.default_rng(5)
    tracker = SurvivorTracker()
    early, late = [floor_xz(-3, 5), floor_xz(3, 6)], [floor_xz(0, 20), floor_xz(5, 22)]
    poses = keyframe_run(tracker, early, rng, range(0, 40))
    poses.update(keyframe_run(tracker, late, rng, range(40, 80)))
    before = {s.id: s.position for s in tracker.survivors()}
    assert len(before) == 4
    # the loop closure moves keyframes 4.. by a rigid correction; 0..3 stay
    C = make_T(rot_y(6.0), [0.8, 0.0, -0.5])
    corrected = {k: (C @ T if k >= 4 else T) for k, T in poses.items()}
    tracker.relocate(lambda k: corrected.get(k))
    after = {s.id: s.position for s in tracker.survivors()}
    for sid in (1, 2):
        assert np.linalg.norm(after[sid] - before[sid]) < 1e-9
    for sid in (3, 4):
        assert np.linalg.norm(after[sid] - apply(C, before[sid])) < 0.03
    # the tracks keep being found where the map now puts the people
    moved = [apply(C, p) for p in late]
    for f in range(80, 90):
        ids = tracker.update(f, [Sighting(p, 0.7, 4.0) for p in moved], keyframe_id=8,
                             keyframe_pose=corrected[7])
        assert ids == [3, 4]
    # an unknown keyframe keeps its sightings where they were
    tracker.relocate(lambda k: None)
    assert len(tracker.survivors()) == 4


def test_relocate_after_a_scale_correction():
    rng = np.random.default_rng(6)
    tracker = SurvivorTracker()
    spots = [floor_xz(-2, 5), floor_xz(2, 6)]
    poses = keyframe_run(tracker, spots, rng, range(30), noise=0.0)
    before = [s.position for s in tracker.survivors()]
    scaled = {k: make_T(T[:3, :3], 2.0 * T[:3, 3]) for k, T in poses.items()}
    tracker.relocate(lambda k: scaled[k], scale=2.0)
    assert np.allclose([s.position for s in tracker.survivors()], 2.0 * np.array(before))


@settings(**SETTINGS)
@given(seed=st.integers(0, 2 ** 31 - 1), n_people=st.integers(1, 6),
       n_frames=st.integers(3, 25), dup=st.floats(0, 0.5), spread=st.floats(0.5, 6.0))
def test_no_track_holds_two_sightings_of_one_frame(seed, n_people, n_frames, dup, spread):
    rng = np.random.default_rng(seed)
    people = rng.uniform(-spread, spread, (n_people, 2))
    tracker = SurvivorTracker()
    for f in range(n_frames):
        sightings = []
        for x, z in people:
            if rng.random() < 0.8:
                sightings.append(Sighting(floor_xz(x, z) + rng.normal(0, 0.3, 3), 0.5,
                                          rng.uniform(0, 20)))
                if rng.random() < dup:                          # a duplicate detection
                    sightings.append(Sighting(floor_xz(x, z) + rng.normal(0, 0.3, 3), 0.4, 5))
        ids = tracker.update(f, sightings)
        assert len(ids) == len(sightings)
        confirmed = [i for i in ids if i is not None]
        assert len(confirmed) == len(set(confirmed))            # one survivor per sighting
    for track in tracker.tracks:
        assert len(set(track.frames)) == len(track.frames)
    assert [s.id for s in tracker.survivors()] == list(range(1, len(tracker) + 1))


@settings(**SETTINGS)
@given(seed=st.integers(0, 2 ** 31 - 1), n_people=st.integers(1, 8),
       frac=st.floats(0.0, 0.95), rng_m=st.floats(0, 30), gap=st.integers(1, 100))
def test_every_in_gate_sighting_matches_when_people_are_far_apart(seed, n_people, frac, rng_m,
                                                                  gap):
    rng = np.random.default_rng(seed)
    grid = rng.permutation(64)[:n_people]
    people = [floor_xz(12.0 * (g % 8), 12.0 * (g // 8)) for g in grid]
    tracker = SurvivorTracker()
    for f in range(3):
        tracker.update(f, [Sighting(p, 0.9, 0.0) for p in people])
    ids = tracker.update(3, [Sighting(p, 0.9, 0.0) for p in people])
    assert ids == list(range(1, n_people + 1))
    # a later frame: a random subset, each sighting anywhere inside its person's gate
    f = 3 + gap
    keep = [j for j in range(n_people) if rng.random() < 0.7]
    sightings = []
    for j in keep:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        radius = frac * (tracker.gate_m + tracker.range_gain * rng_m)
        sightings.append(Sighting(people[j] + radius * direction, 0.5, rng_m))
    order = rng.permutation(len(keep))
    ids = tracker.update(f, [sightings[i] for i in order])
    assert ids == [keep[i] + 1 for i in order]
    assert len(tracker.tracks) == n_people


def test_weighted_median():
    assert weighted_median(np.array([1.0, 2.0, 10.0]), np.ones(3)) == 2.0
    assert weighted_median(np.array([1.0, 2.0]), np.ones(2)) == 1.5
    assert weighted_median(np.array([1.0, 2.0, 10.0]), np.array([1.0, 1.0, 5.0])) == 10.0
    rows = weighted_median(np.array([[3.0, 1.0, 2.0], [0.0, 0.0, 9.0]]), np.ones((2, 3)))
    assert np.allclose(rows, [2.0, 0.0])


def test_tracker_rejects_bad_input():
    tracker = SurvivorTracker()
    ids = tracker.update(0, [Sighting(np.array([np.nan, 0, 0]), 0.9, 1.0),
                             Sighting(floor_xz(1, 1), 0.9, 1.0)])
    assert ids == [None, None] and len(tracker.tracks) == 1
    with pytest.raises(ValueError):
        tracker.update(1, [Sighting(floor_xz(1, 1))], keyframe_id=3)
    with pytest.raises(ValueError):
        SurvivorTracker(gate_m=0)


# -- survivors.csv ---------------------------------------------------------------------------
def test_survivors_csv_round_trip(tmp_path):
    survivors = [Survivor(1, np.array([1.23456, -0.5, 12.0]), 3, 250, 180, 0.91234, False),
                 Survivor(2, np.array([-4.0, 0.0004, 7.777]), 10, 40, 25, 0.5, True)]
    path = str(tmp_path / "survivors.csv")
    with open(path, "w") as handle:
        handle.write("old")
    write_survivors_csv(path, survivors)
    with open(path) as handle:
        text = handle.read()
    header = "id,x,y,z,first_frame,last_frame,frames_seen,best_confidence,moving"
    assert text.splitlines()[0] == header
    assert text.splitlines()[1] == "1,1.235,-0.500,12.000,3,250,180,0.912,0"
    assert text.splitlines()[2] == "2,-4.000,0.000,7.777,10,40,25,0.500,1"
    back = read_survivors_csv(path)
    assert len(back) == 2
    for a, b in zip(survivors, back):
        assert np.allclose(a.position, b.position, atol=5e-4)
        assert (a.id, a.first_frame, a.last_frame, a.frames_seen, a.moving) == \
               (b.id, b.first_frame, b.last_frame, b.frames_seen, b.moving)
        assert a.best_confidence == pytest.approx(b.best_confidence, abs=5e-4)
    assert sorted(os.listdir(str(tmp_path))) == ["survivors.csv"]   # no temp file left
    write_survivors_csv(path, [])
    assert read_survivors_csv(path) == []
    with open(path) as handle:
        assert handle.read() == ",".join(SURVIVORS_HEADER) + "\n"


def test_survivors_csv_from_the_tracker(tmp_path):
    rng = np.random.default_rng(8)
    tracker = SurvivorTracker()
    run(tracker, rng, [still(floor_xz(1, 5)), still(floor_xz(-2, 9))],
        lambda f: floor_xz(0, 0), range(20), false_rate=0.0)
    path = str(tmp_path / "survivors.csv")
    write_survivors_csv(path, tracker.survivors())
    back = read_survivors_csv(path)
    assert [s.id for s in back] == [1, 2]
    assert np.allclose([s.position for s in back], [s.position for s in tracker.survivors()],
                       atol=5e-4)


# -- all together ----------------------------------------------------------------------------
def test_boxes_to_survivors_end_to_end():
    """A pitched camera stands, then walks towards three standers (14 to 25 m away) and a
    walker; noisy boxes (1.5 px: 1.2 m along the ray at 25 m) are placed on a plane fitted
    from a noisy map and tracked: one survivor each, where they stand, only the walker
    moving."""
    rng = np.random.default_rng(9)
    h = 1.6
    points, poses, G = room_scene(rng, h, noise=0.01)
    plane = fit_ground_plane(points, poses, rng=0)
    standers = [np.array([-2.0, h, 14.0]), np.array([2.5, h, 18.0]), np.array([0.5, h, 25.0])]

    def walker(f):
        return np.array([-3.0 + 0.08 * min(f, 50), h, 10.0])

    tracker = SurvivorTracker()
    record = {}
    for f in range(160):
        T_wc = G @ camera_pose_g(0.3 * math.sin(f / 15.0), 0.08 * max(0, f - 40), 0.0,
                                 2.0 * math.sin(f / 7.0) + 6.0)
        sightings, who = [], []
        for j, foot_g in enumerate(standers + [walker(f)]):
            box, _ = box_of(K, T_wc, G, foot_g)
            if box[3] > SIZE[1] or box[2] < 0 or box[0] > SIZE[0] or rng.random() > 0.9:
                continue                                        # out of view or missed
            noisy = (box[0] + rng.normal(0, 1.0), box[1], box[2] + rng.normal(0, 1.0),
                     box[3] + rng.normal(0, 1.5), box[4])
            got = place_person(noisy, K, T_wc, plane, image_size=SIZE)
            if got is not None:
                sightings.append(Sighting.from_placement(got, noisy[4]))
                who.append(j)
        for sid, j in zip(tracker.update(f, sightings), who):
            if sid is not None:
                record.setdefault(j, set()).add(sid)
    survivors = {s.id: s for s in tracker.survivors()}
    assert len(survivors) == 4 and all(len(v) == 1 for v in record.values())
    for j, foot_g in enumerate(standers + [walker(160)]):
        s = survivors[next(iter(record[j]))]
        last_range = np.linalg.norm(apply(G, foot_g) - T_wc[:3, 3])   # 4 to 15 m at the end
        assert np.linalg.norm(s.position - apply(G, foot_g)) < 0.1 + 0.03 * last_range
        assert s.moving == (j == 3)


class _FakeSlam(object):
    """What MetricView reads from a SlamSystem: status().keyframes, keyframe_poses(),
    map_points()."""

    def __init__(self, poses, points):
        self.poses = {k: T for k, T in enumerate(poses)}
        self.points = points

    def status(self):
        from types import SimpleNamespace
        return SimpleNamespace(keyframes=len(self.poses))

    def keyframe_poses(self):
        return dict(self.poses)

    def map_points(self):
        return self.points


def test_metric_view_puts_the_floor_the_camera_height_below_any_camera():
    from rescue_vslam.survivors.metric import MetricView
    rng = np.random.default_rng(4)
    h_map, h_m = 0.25, 0.6                                   # map units; the robot's camera
    points, poses, G = walled_corridor(rng, h_map, 300, 900, 0.01 * h_map)
    view = MetricView(_FakeSlam(poses, points), h_m, warn=lambda msg: None)
    for _ in range(3):                                       # the keeper's first estimates
        view._keyframes = -1
        view.refresh()
    assert view.metric and view.scale == pytest.approx(h_m / h_map, rel=0.02)
    T = poses[3].copy()
    T[:3, 3] *= view.scale
    floor = view.plane_for(T)
    assert floor.height(T[:3, 3]) == pytest.approx(h_m, abs=1e-9)
    assert angle_deg(floor.normal, G[:3, :3] @ UP_G) < 2.0
    # without a camera height the view stays in map units and gives the fitted plane
    raw = MetricView(_FakeSlam(poses, points), None)
    raw.refresh()
    assert not raw.metric and raw.scale == 1.0
    assert raw.plane_for(poses[3]) is raw.plane and raw.plane is not None


def test_a_walker_seen_in_two_glimpses_is_one_moving_survivor():
    # a walker crosses the view for 4 frames, is out of it for 4 s, and is seen again 2.1 m
    # further for 7 frames (the rescue scenario's walker, seed 7): one survivor, moving
    tr = SurvivorTracker(fps=10.0)
    rng = np.random.default_rng(2)
    ids = []
    for f in range(340, 344):
        p = np.array([-1.05, 0.43, 11.49]) + np.array([-0.035, 0, 0.03]) * (f - 340)
        ids += tr.update(f, [Sighting(p + rng.normal(0, 0.03, 3), 0.9, sigma=0.05)])
    for f in range(387, 394):
        p = np.array([-2.6, 0.43, 12.86]) + np.array([-0.035, 0, 0.03]) * (f - 387)
        ids += tr.update(f, [Sighting(p + rng.normal(0, 0.03, 3), 0.9, sigma=0.05)])
    survivors = tr.survivors()
    assert len(survivors) == 1 and survivors[0].moving
    assert set(i for i in ids if i is not None) == {survivors[0].id}
