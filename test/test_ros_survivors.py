"""The ROS layer of the survivors without a ROS master: the map frame's axes
(rescue_vslam_ros.frames), detections paired with poses (rescue_vslam_ros.pairing), and the
survivors' messages, markers and recorder rows (rescue_vslam_ros.survivors; skipped where
the generated messages cannot be imported)."""

import io

import numpy as np
import pytest

from rescue_vslam_ros import frames
from rescue_vslam_ros.pairing import PosePairing

MS = 1000000


def rot_z(deg):
    a = np.radians(deg)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return T


def at(x, y=0.0, z=0.0, T=None):
    out = np.eye(4) if T is None else T.copy()
    out[:3, 3] = [x, y, z]
    return out


# -- frames -----------------------------------------------------------------------------------

def test_optical_forward_is_ros_x():
    # the camera's optical axis (z forward) is map's x; its down (y) is map's -z
    assert np.allclose(frames.points_to_map(np.array([0.0, 0.0, 1.0])), [1.0, 0.0, 0.0])
    assert np.allclose(frames.points_to_map(np.array([0.0, 1.0, 0.0])), [0.0, 0.0, -1.0])
    assert np.allclose(frames.points_to_map(np.array([1.0, 0.0, 0.0])), [0.0, -1.0, 0.0])
    rng = np.random.default_rng(0)
    P = rng.normal(size=(5, 3))
    assert np.allclose(frames.points_from_map(frames.points_to_map(P)), P)
    T = at(1, 2, 3, rot_z(30))
    assert np.allclose(frames.pose_from_map(frames.pose_to_map(T)), T)
    # the camera stays optical: its pose in map maps its own points like the points do
    p_cam = np.array([0.3, -0.2, 2.0])
    world = (T @ np.append(p_cam, 1.0))[:3]
    assert np.allclose((frames.pose_to_map(T) @ np.append(p_cam, 1.0))[:3],
                       frames.points_to_map(world))


def test_pose_parts_round_trip_and_interpolation():
    T = at(1.0, -2.0, 0.5, rot_z(40))
    position, q = frames.pose_parts(T)
    assert np.allclose(frames.pose_matrix(position, q), T)
    A, B = at(0, 0, 0), at(2, 0, 0, rot_z(90))
    assert np.allclose(frames.interpolate_pose(A, B, 0.0), A)
    assert np.allclose(frames.interpolate_pose(A, B, 1.0), B)
    assert np.allclose(frames.interpolate_pose(A, B, 0.5), at(1, 0, 0, rot_z(45)))


def test_quaternion_between():
    for a, b in [([0, 0, 1], [0, 0, 1]), ([0, 0, 1], [1, 0, 0]), ([0, 0, 1], [0, 0, -1]),
                 ([0, 0, 1], [0.1, -0.2, 0.97])]:
        q = frames.quaternion_between(a, b)
        R = frames.pose_matrix((0, 0, 0), q)[:3, :3]
        want = np.asarray(b, float) / np.linalg.norm(b)
        assert np.allclose(R @ np.asarray(a, float), want, atol=1e-9)


# -- pairing ----------------------------------------------------------------------------------

def test_exact_stamps_pair_whichever_comes_first():
    p = PosePairing()
    assert p.add_detections(100 * MS, "d100", now=0) == []        # the pose comes later
    (got,) = p.add_pose(100 * MS, at(1))
    assert (got.stamp, got.item, got.exact) == (100 * MS, "d100", True)
    assert np.allclose(got.pose, at(1))
    p.add_pose(200 * MS, at(2))
    (got,) = p.add_detections(200 * MS, "d200", now=0)           # the pose was there
    assert got.exact and np.allclose(got.pose, at(2))
    assert (p.exact, p.interpolated, p.dropped, p.pending) == (2, 0, 0, 0)


def test_a_skipped_image_gets_the_interpolated_pose():
    p = PosePairing(max_gap_ns=300 * MS)
    p.add_pose(100 * MS, at(1.0))
    assert p.add_detections(200 * MS, "d200", now=0) == []        # may still come
    (got,) = p.add_pose(300 * MS, at(3.0))                        # SLAM went past it
    assert not got.exact and np.allclose(got.pose, at(2.0))
    # beyond the gap: dropped
    p.add_pose(1000 * MS, at(10.0))
    assert p.add_detections(700 * MS, "d700", now=0) == []
    assert p.dropped == 1 and p.interpolated == 1
    # before every pose kept: dropped
    assert p.add_detections(50 * MS, "d50", now=0) == [] and p.dropped == 2


def test_exact_only_and_timeout():
    p = PosePairing(max_gap_ns=0, timeout_ns=1000 * MS)
    p.add_pose(100 * MS, at(1))
    p.add_detections(150 * MS, "a", now=0)
    assert p.add_pose(200 * MS, at(2)) == [] and p.dropped == 1   # no interpolation
    p.add_detections(300 * MS, "b", now=0)
    assert p.expire(now=500 * MS) == 0 and p.pending == 1
    assert p.expire(now=1500 * MS) == 1 and p.pending == 0


def test_bounded_buffers():
    p = PosePairing(keep_poses=3, keep_pending=2)
    for k in range(10):
        p.add_pose(k * MS, at(k))
    assert p.pose_at(9 * MS) is not None and p.pose_at(6 * MS) is None
    for k in range(20, 25):
        p.add_detections(k * MS, k, now=0)
    assert p.pending == 2 and p.dropped == 3


# -- messages ---------------------------------------------------------------------------------

def _ros():
    try:
        import rospy  # noqa: F401
        from rescue_vslam.msg import SurvivorArray  # noqa: F401  (the workspace's messages)
        from rescue_vslam_ros import survivors
    except ImportError as exc:
        pytest.skip("ROS messages not importable (%s): run through ./rescue test or "
                    "./rescue env" % exc)
    return survivors


def wire(msg):
    buffer = io.BytesIO()
    msg.serialize(buffer)
    return type(msg)().deserialize(buffer.getvalue())


def live(sid, position, moving=False, first=1000, last=2000):
    from rescue_vslam.survivors.live import LiveSurvivor
    return LiveSurvivor(sid, np.array(position, float), first * 1e-9, last * 1e-9, first, last,
                        7, 0.87, moving)


def test_marker_layout_a_cylinder_and_a_label_each():
    survivors = _ros()
    specs = survivors.marker_layout([live(3, [1, 2, 0]), live(5, [4, 0, -0.2], moving=True)],
                                    height=1.6, radius=0.3)
    assert [(m.kind, m.id) for m in specs] == [("cylinder", 3), ("text", 3), ("cylinder", 5),
                                               ("text", 5)]
    body, text = specs[0], specs[1]
    assert np.allclose(body.position, [1, 2, 0.8]) and np.allclose(body.scale, [0.6, 0.6, 1.6])
    assert body.rgba == survivors.STILL_RGBA and specs[2].rgba == survivors.MOVING_RGBA
    assert text.text == "S3 0.87" and specs[3].text == "S5 0.87 moving"
    assert text.position[2] > body.position[2] + 0.8                 # above the cylinder
    # standing along the ground plane's normal
    up = np.array([0.0, 0.6, 0.8])
    (body, _) = survivors.marker_layout([live(1, [0, 0, 0])], up=up, height=2.0)
    R = frames.pose_matrix((0, 0, 0), body.orientation)[:3, :3]
    assert np.allclose(R[:, 2], up) and np.allclose(body.position, up)


def test_labels_of_survivors_close_together_cover_no_other_cylinder_or_label():
    """Six survivors within 0.6 m (people huddled in a room): seen from above, each label
    stays clear of the other cylinders and of every other label (rviz's top view draws text
    along the map's +x); a lone survivor's label keeps the first spot, on the +y side."""
    survivors = _ros()
    rng = np.random.default_rng(2)
    found = [live(i + 1, [float(x), float(y), 0.0], moving=bool(i % 2))
             for i, (x, y) in enumerate(rng.uniform(-0.3, 0.3, size=(6, 2)))]
    height, radius = 1.7, 0.25
    specs = survivors.marker_layout(found, height=height, radius=radius)
    text_h = 0.3 * height
    boxes, discs = [], []
    for m in specs:
        x, y = m.position[0], m.position[1]           # along the text (+x), across it
        if m.kind == "text":
            w = len(m.text) * survivors.LABEL_CHAR_WIDTH * text_h
            boxes.append((m.id, (x - w / 2, y - text_h / 2, x + w / 2, y + text_h / 2)))
        else:
            discs.append((m.id, (x - radius, y - radius, x + radius, y + radius)))

    def overlap(a, b):
        return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])

    for i, (k, box) in enumerate(boxes):
        assert not any(overlap(box, d) for j, d in discs if j != k), k
        assert not any(overlap(box, other) for _, other in boxes[i + 1:]), k
    lone = survivors.marker_layout([live(9, [2.0, 3.0, 0.0])], height=height, radius=radius)[1]
    assert lone.position[1] > 3.0 + radius and abs(lone.position[0] - 2.0) < 1e-9


def test_markers_and_survivor_array_messages():
    survivors = _ros()
    import rospy
    from std_msgs.msg import Header
    from visualization_msgs.msg import Marker
    header = Header(stamp=rospy.Time(5, 7), frame_id="map")
    found = [live(1, [1.5, -2.0, 0.1], first=1700000000123456789, last=1700000001000000000)]
    markers = wire(survivors.markers_msg(header, survivors.marker_layout(found)))
    assert markers.markers[0].action == Marker.DELETEALL
    assert [(m.type, m.ns, m.id) for m in markers.markers[1:]] == [
        (Marker.CYLINDER, "survivors", 1), (Marker.TEXT_VIEW_FACING, "survivor_labels", 1)]
    assert {m.header.frame_id for m in markers.markers} == {"map"}
    msg = wire(survivors.survivor_array_msg(header, found))
    assert msg.header.frame_id == "map" and len(msg.survivors) == 1
    s = msg.survivors[0]
    assert (s.id, s.frames_seen, s.moving) == (1, 7, False)
    assert (s.position.x, s.position.y, s.position.z) == (1.5, -2.0, 0.1)
    assert s.first_seen.to_nsec() == 1700000000123456789
    assert s.last_seen.to_nsec() == 1700000001000000000
    assert abs(s.best_confidence - 0.87) < 1e-6


def test_recorder_rows_in_the_trajectory_axes():
    survivors = _ros()
    import rospy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from std_msgs.msg import Header
    from rescue_vslam.io.slam_files import tum_text
    from rescue_vslam.survivors.csvfile import survivors_csv_text
    header = Header(stamp=rospy.Time(2), frame_id="map")
    stamps = [10 ** 9 + k * 10 ** 8 for k in range(5)]           # images 0..4

    def index(stamp):
        return stamps.index(stamp.to_nsec())

    msg = survivors.survivor_array_msg(
        header, [live(1, [3.0, 1.0, -0.5], first=stamps[1], last=stamps[4])])
    (row,) = survivors.survivor_rows(wire(msg), index)
    # map x forward, y left, z up -> the first camera's x right, y down, z forward
    assert np.allclose(row.position, [-1.0, 0.5, 3.0])
    assert (row.first_frame, row.last_frame, row.frames_seen) == (1, 4, 7)
    assert survivors_csv_text([row]).splitlines() == [
        "id,x,y,z,first_frame,last_frame,frames_seen,best_confidence,moving",
        "1,-1.000,0.500,3.000,1,4,7,0.870,0"]
    path = Path(header=header)
    T = at(0.2, 0.0, 1.0, rot_z(10))                                # optical world
    for k in (0, 2):
        position, q = frames.pose_parts(frames.pose_to_map(T))
        pose = PoseStamped(header=Header(stamp=rospy.Time(nsecs=stamps[k]), frame_id="map"))
        (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) = position
        (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
         pose.pose.orientation.w) = q
        path.poses.append(pose)
    rows = survivors.trajectory_rows(wire(path), index, fps=10.0)
    assert [(i, t) for i, t, _ in rows] == [(0, 0.0), (2, 0.2)]
    assert np.allclose(rows[1][2], T)
    assert tum_text(rows).splitlines()[1].startswith("0.200000 0.200000000 0.000000000 1.0")


def test_cloud_xyz():
    survivors = _ros()
    from sensor_msgs import point_cloud2
    from sensor_msgs.msg import PointField
    from std_msgs.msg import Header
    P = np.array([[1.0, 2.0, 3.0], [np.nan, 0.0, 0.0], [-1.5, 0.25, 8.0]], np.float32)
    got = survivors.cloud_xyz(wire(point_cloud2.create_cloud_xyz32(Header(), P)))
    assert np.allclose(got, P[[0, 2]])
    # other layouts: through point_cloud2.read_points
    fields = [PointField("x", 0, PointField.FLOAT64, 1), PointField("y", 8, PointField.FLOAT64, 1),
              PointField("z", 16, PointField.FLOAT64, 1)]
    cloud = point_cloud2.create_cloud(Header(), fields, [tuple(map(float, p)) for p in P])
    assert np.allclose(survivors.cloud_xyz(wire(cloud)), P[[0, 2]])
    assert survivors.cloud_xyz(point_cloud2.create_cloud_xyz32(Header(), [])).shape == (0, 3)


def test_a_whole_trajectory_replaces_the_poses():
    p = PosePairing(max_gap_ns=300 * MS, keep_poses=3)
    p.add_detections(150 * MS, "a", now=0)
    p.add_detections(400 * MS, "b", now=0)                        # beyond the trajectory
    (got,) = p.replace_poses([(k * 100 * MS, at(k)) for k in range(4)])
    assert got.item == "a" and np.allclose(got.pose, at(1.5)) and p.pending == 1
    assert p.pose_at(0) is None and p.pose_at(300 * MS) is not None   # the latest 3 kept
    # the same trajectory, rescaled: it replaces the old poses
    (got,) = p.replace_poses([(k * 100 * MS, at(2 * k)) for k in range(5)])
    assert got.item == "b" and got.exact and np.allclose(got.pose, at(8))
    assert np.allclose(p.pose_at(300 * MS), at(6))


def test_path_history_keeps_what_falls_off_a_bounded_path():
    """slam_node publishes only its latest ``path_length`` poses; the recorder's trajectory
    must still hold every pose, each once and in order, and the newest message's version of
    the poses it still carries (those BA may have moved)."""
    import rospy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from rescue_vslam_ros.survivors import PathHistory

    def path(first, last, x):
        msg = Path()
        for k in range(first, last + 1):
            pose = PoseStamped()
            pose.header.stamp = rospy.Time(k)
            pose.pose.position.x = x
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg

    history = PathHistory()
    bound = 5
    for n in range(1, 23):   # frame n arrives: the path is frames max(0, n-bound+1) .. n
        history.add(path(max(0, n - bound + 1), n, float(n)))
    poses = history.poses()
    stamps = [p.header.stamp.secs for p in poses]
    assert stamps == list(range(0, 23))
    assert all(p.pose.position.x == 22.0 for p in poses[-bound:])   # the latest message's
    assert poses[0].pose.position.x == 4.0    # frame 0 last seen in the 4th message
    # a SLAM reset: an empty path, then a new map's; nothing recorded before is lost
    history.add(Path())
    assert [p.header.stamp.secs for p in history.poses()] == list(range(0, 23))
    history.add(path(30, 32, 1.0))
    assert [p.header.stamp.secs for p in history.poses()] == list(range(0, 23)) + [30, 31, 32]
