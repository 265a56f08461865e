"""rescue_vslam.survivors.live: survivors from a stream of posed images (what survivor_node
runs), on a synthetic corridor with exact geometry: two people standing on a flat floor, a
camera walking towards them."""

import numpy as np
import pytest

from rescue_vslam.survivors.live import LiveSurvivors, scale_change, spread

K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
SIZE = (640, 480)
H = 1.0                                   # camera height above the floor (floor: y = +1)
PEOPLE = {1: np.array([1.0, H, 8.0]), 2: np.array([-1.5, H, 10.0])}
# optical -> ROS axes, as slam_node publishes the map
OPT_TO_ROS = np.array([[0, 0, 1, 0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float)


def camera(k):
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.1 * k]       # walking forward, 1 m/s at 10 fps
    return T


def floor_points(seed=0):
    rng = np.random.default_rng(seed)
    floor = np.column_stack([rng.uniform(-3, 3, 600), np.full(600, H),
                             rng.uniform(0.5, 14, 600)])
    walls = np.column_stack([rng.choice([-3.0, 3.0], 200), rng.uniform(-1.2, H, 200),
                             rng.uniform(0.5, 14, 200)])
    return np.vstack([floor, walls])


def box(T_wc, foot, height=1.7, width=0.5, conf=0.9):
    """The person's box seen from T_wc: head to feet, ``width`` wide."""
    R, c = T_wc[:3, :3], T_wc[:3, 3]
    pts = [foot, foot - np.array([0.0, height, 0.0])]
    uv = []
    for p in pts:
        q = R.T @ (p - c)
        uv.append(K @ (q / q[2]))
    depth = (R.T @ (foot - c))[2]
    half = 0.5 * width * K[0, 0] / depth
    return (uv[0][0] - half, uv[1][1], uv[0][0] + half, uv[0][1], conf)


def run(frames=30, to=np.eye(4)):
    """The stream in the axes ``to`` (optical world, or ROS's map): LiveSurvivors after it."""
    live = LiveSurvivors(K)
    poses = [to @ camera(k) for k in range(frames)]
    pts = floor_points() @ to[:3, :3].T
    live.set_map(pts, poses[:5])
    people = {pid: to[:3, :3] @ p for pid, p in PEOPLE.items()}
    for k in range(frames):
        boxes = [box(camera(k), PEOPLE[pid]) for pid in sorted(PEOPLE)]
        live.observe(int(k * 1e8), k * 0.1, poses[k], boxes, SIZE)
    return live, people, poses


def test_two_people_two_survivors_at_their_feet():
    live, people, _ = run()
    assert live.plane is not None
    found = live.survivors()
    assert [s.id for s in found] == [1, 2]
    for s, pid in zip(found, (1, 2)):
        assert np.linalg.norm(s.position - people[pid]) < 0.05
        assert (s.first_key, s.last_key, s.frames_seen) == (0, int(29 * 1e8), 30)
        assert s.first_time == 0.0 and abs(s.last_time - 2.9) < 1e-9
        assert not s.moving and s.best_confidence == pytest.approx(0.9)


def test_the_same_in_ros_map_axes():
    # survivor_node works in map (ROS axes); the camera's own frame stays optical
    live, people, _ = run(to=OPT_TO_ROS)
    found = live.survivors()
    assert [s.id for s in found] == [1, 2]
    for s, pid in zip(found, (1, 2)):
        assert np.linalg.norm(s.position - people[pid]) < 0.05


def test_without_a_plane_the_map_points_place_them():
    live = LiveSurvivors(K)
    rng = np.random.default_rng(1)
    # points on the people only (no floor): depth from the points inside the box
    pts = np.vstack([p + np.column_stack([rng.uniform(-0.2, 0.2, 40), rng.uniform(-1.6, 0, 40),
                                          rng.uniform(-0.05, 0.05, 40)])
                     for p in PEOPLE.values()])
    live.set_map(pts, [camera(0), camera(1)])
    assert live.plane is None
    for k in range(10):
        live.observe(k, k * 0.1, camera(k), [box(camera(k), PEOPLE[1])], SIZE)
    (s,) = live.survivors()
    assert np.linalg.norm(s.position[[0, 2]] - PEOPLE[1][[0, 2]]) < 0.3


def test_a_person_keeps_the_id_after_a_gap():
    live, _, _ = run(frames=10)
    for k in range(10, 40):                 # nobody seen: boxes of other classes filtered
        live.observe(int(k * 1e8), k * 0.1, camera(k), [], SIZE)
    for k in range(40, 45):
        live.observe(int(k * 1e8), k * 0.1, camera(k), [box(camera(k), PEOPLE[2])], SIZE)
    found = live.survivors()
    assert [s.id for s in found] == [1, 2]
    assert found[1].last_key == int(44 * 1e8) and found[1].frames_seen == 15


def test_follow_a_rescaled_trajectory():
    live, people, poses = run()
    new = {}
    for k, T in enumerate(poses):
        S = T.copy()
        S[:3, 3] *= 2.0
        new[int(k * 1e8)] = S
    assert live.follow(new) == pytest.approx(2.0)
    for s, pid in zip(live.survivors(), (1, 2)):
        assert np.linalg.norm(s.position - 2.0 * people[pid]) < 0.1
    # the same trajectory again: nothing moves
    before = [s.position for s in live.survivors()]
    assert live.follow(new) == pytest.approx(1.0)
    for a, s in zip(before, live.survivors()):
        assert np.allclose(a, s.position)


def test_follow_a_moved_trajectory():
    # a loop closure shifts every camera 0.5 m to the left: the survivors go with them
    live, people, poses = run()
    shift = np.eye(4)
    shift[:3, 3] = [-0.5, 0.0, 0.0]
    assert live.follow({int(k * 1e8): shift @ T for k, T in enumerate(poses)}) == \
        pytest.approx(1.0)
    for s, pid in zip(live.survivors(), (1, 2)):
        assert np.linalg.norm(s.position - (people[pid] + [-0.5, 0.0, 0.0])) < 0.05


def test_scale_change_and_spread():
    a = {k: camera(k) for k in range(5)}
    b = {k: np.diag([1.0, 1.0, 1.0, 1.0]) @ camera(k) for k in range(5)}
    for T in b.values():
        T[:3, 3] *= 3.0
    assert scale_change(a, b) == pytest.approx(3.0)
    assert scale_change(a, {0: b[0]}) == 1.0                 # one shared camera: no idea
    assert scale_change({0: camera(0), 1: camera(0)}, {0: camera(0), 1: camera(1)}) == 1.0
    assert spread(list(range(10)), 20) == list(range(10))
    got = spread(list(range(1000)), 5)
    assert got[0] == 0 and got[-1] == 999 and len(got) == 5
