"""``hold_centre_in_turns``: a tracked frame that turned since the previous one keeps that
one's camera centre (with the rotation the views show) when its tracked step is in neither
the views nor the motion model (a false baseline), and only then."""

import math

import numpy as np

from rescue_vslam.slam.geometry import camera_centre, make_T


def _rot_y(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0],
                     [-math.sin(a), 0.0, math.cos(a)]])


def _scene(camera, n=400, seed=0, near=3.0, far=10.0):
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-1.5, 1.5, n), rng.uniform(near, far, n)]
    return X, rng.integers(0, 256, size=(n, 32), dtype=np.uint8)


def _frame(camera, index, X, desc, T_cw):
    """The frame of the points seen from ``T_cw`` (exact pixels), its point ids set."""
    from rescue_vslam.slam.features import Frame
    Xc = X @ T_cw[:3, :3].T + T_cw[:3, 3]
    uv = Xc[:, :2] / Xc[:, 2:3] * [camera.fx, camera.fy] + [camera.cx, camera.cy]
    ids = np.flatnonzero((Xc[:, 2] > 0.5) & (uv[:, 0] >= 0) & (uv[:, 0] < camera.width)
                         & (uv[:, 1] >= 0) & (uv[:, 1] < camera.height))
    f = Frame(index, index / 10.0, uv[ids], np.zeros(len(ids), dtype=np.int32), desc[ids], 1.2,
              (camera.width, camera.height))
    f.point_ids[:] = ids
    return f


def _pose(R, centre):
    return make_T(R, -R @ np.asarray(centre, dtype=np.float64))


def _held(camera, X, desc, true_prev, true_now, tracked_now, velocity=None):
    """Run the check on a pair of frames made from the true poses, the second tracked at
    ``tracked_now``, the motion model at ``velocity`` (None: none, as after a
    relocalisation); -> its pose afterwards and whether the centre was held."""
    from rescue_vslam.slam import SlamSystem, load_params
    system = SlamSystem(camera, load_params(overrides={"threaded": False}))
    try:
        system.map.pos = np.asarray(X, dtype=np.float64)
        prev = _frame(camera, 0, X, desc, true_prev)
        prev.T_cw = true_prev
        now = _frame(camera, 1, X, desc, true_now)
        now.T_cw = tracked_now.copy()
        system.tracker.last_frame = prev
        system.tracker.velocity = velocity
        system._hold_centre_if_turning(now)
        return now.T_cw, bool(system.held_centres)
    finally:
        system.close()


def test_a_turn_on_the_spot_tracked_with_a_false_step_keeps_the_centre(synthetic_camera):
    X, desc = _scene(synthetic_camera)
    prev, now = _pose(np.eye(3), [0, 0, 0]), _pose(_rot_y(4.0), [0, 0, 0])
    tracked = _pose(_rot_y(4.0), [0.25, 0.0, 0.1])        # the map's pose: a step not in the views
    T, held = _held(synthetic_camera, X, desc, prev, now, tracked)
    assert held
    assert np.allclose(camera_centre(T), 0.0, atol=1e-9)
    assert np.allclose(T[:3, :3], now[:3, :3], atol=1e-6)   # the rotation the views show


def test_a_step_the_views_cannot_show_is_left_alone(synthetic_camera):
    """A far scene (a car in a curve): the tracked step moves the pixels by less than the
    rotation test tolerates, so a rotation alone explaining the matches says nothing."""
    X, desc = _scene(synthetic_camera, near=200.0, far=400.0)
    prev, now = _pose(np.eye(3), [0, 0, 0]), _pose(_rot_y(4.0), [0.3, 0, 1.0])
    T, held = _held(synthetic_camera, X, desc, prev, now, now)
    assert not held and np.allclose(T, now)


def test_a_turn_while_walking_on_is_left_alone(synthetic_camera):
    X, desc = _scene(synthetic_camera)
    prev, now = _pose(np.eye(3), [0, 0, 0]), _pose(_rot_y(4.0), [0.3, 0, 0.4])
    T, held = _held(synthetic_camera, X, desc, prev, now, now)
    assert not held and np.allclose(T, now)          # the views show the step



def test_a_sideways_step_a_rotation_can_mimic_is_left_alone_when_walking_on(synthetic_camera):
    """A poster 3.5 m ahead seen while stepping 0.27 m sideways and turning 6 degrees (the
    synthetic loop's camera): the step moves its pixels by ~26 px, yet a rotation of a few
    degrees explains the matches within 3 px (bas-relief), so the views cannot tell. The
    motion model, which has the camera walking, keeps the step (holding it broke the
    synthetic loop); with the camera standing before, the same views are a turn on the
    spot."""
    rng = np.random.default_rng(3)
    n = 400
    X = np.c_[rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n), rng.uniform(3.4, 3.6, n)]
    desc = rng.integers(0, 256, size=(n, 32), dtype=np.uint8)
    prev = _pose(np.eye(3), [0, 0, 0])
    now = _pose(_rot_y(6.0), [0.27, 0, 0])
    from rescue_vslam.slam.tracking import pure_rotation
    p1 = _frame(synthetic_camera, 0, X, desc, prev)
    p2 = _frame(synthetic_camera, 1, X, desc, now)
    common = np.intersect1d(p1.point_ids, p2.point_ids)
    uv1 = p1.uv[np.searchsorted(p1.point_ids, common)]
    uv2 = p2.uv[np.searchsorted(p2.point_ids, common)]
    assert pure_rotation(uv1, uv2, synthetic_camera.K) is not None   # the views can't tell
    walking = now @ np.linalg.inv(prev)                              # the same step before
    T, held = _held(synthetic_camera, X, desc, prev, now, now, velocity=walking)
    assert not held and np.allclose(T, now)
    T, held = _held(synthetic_camera, X, desc, prev, now, now, velocity=np.eye(4))
    assert held and np.allclose(camera_centre(T), 0.0, atol=1e-9)
