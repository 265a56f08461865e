#!/usr/bin/env python3
"""rostest node (rep105.test): REP-105 tf with wheel odometry, slam/odometry, nothing current
while not tracking, slam/save and slam/reset, /diagnostics from slam, detector and recorder.

The test node is the wheel odometry: odom -> base_link on tf at 50 Hz, a slow drive forward
and a turn, which SLAM knows nothing of; map -> odom must then absorb the difference so that
map -> odom -> base_link -> camera_optical is SLAM's camera pose at each image's stamp."""

import math
import os
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image
from std_srvs.srv import Empty, Trigger
from tf2_msgs.msg import TFMessage

import ros_test_common as common
from rescue_vslam.msg import SlamStatus
from rescue_vslam_ros import frames

CAMERA = "camera_optical"


def odom_pose(t):
    """The fake odometry's odom -> base_link at time t (s): constant velocity and turn rate,
    so that tf's interpolation (linear, slerp) is exact between any two samples, and a /tf
    message this busy test node drops does not move what it looks up (a curved path did, by
    2 mm: seen once)."""
    yaw = 0.05 * t
    return (0.3 * t, 0.05 * t, 0.0), (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def matrix(transform):
    p, q = transform.translation, transform.rotation
    return frames.pose_matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def pose_of(pose):
    p, q = pose.position, pose.orientation
    return frames.pose_matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


class Rep105Test(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_rep105")
        cls.start = rospy.get_time()
        cls.stop = threading.Event()
        cls.odom_thread = threading.Thread(target=cls.drive, daemon=True)
        cls.odom_thread.start()
        cls.buffer = tf2_ros.Buffer(rospy.Duration(120))
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.poses = common.Collector("slam/pose", PoseStamped, queue_size=200)
        cls.odometry = common.Collector("slam/odometry", Odometry, queue_size=200)
        cls.status = common.Collector("slam/status", SlamStatus, queue_size=500)
        cls.diagnostics = common.Collector("/diagnostics", DiagnosticArray, queue_size=200)
        cls.tf = common.Collector("/tf", TFMessage, queue_size=2000)
        # an image subscriber: camera_node waits for this node too (wait_nodes)
        cls.images = rospy.Subscriber("camera/image_raw", Image, lambda msg: None,
                                      queue_size=1, buff_size=2 ** 24)
        # run until SLAM has tracked a good while
        cls.poses.wait_for(lambda m: True, 120)
        deadline = time.time() + 60
        while time.time() < deadline and cls.poses.count() < 25:
            time.sleep(0.2)

    @classmethod
    def tearDownClass(cls):
        cls.stop.set()

    @classmethod
    def drive(cls):
        broadcaster = tf2_ros.TransformBroadcaster()
        while not cls.stop.is_set() and not rospy.is_shutdown():
            now = rospy.Time.now()
            (x, y, z), (qx, qy, qz, qw) = odom_pose(now.to_sec() - cls.start)
            t = TransformStamped()
            t.header.stamp, t.header.frame_id, t.child_frame_id = now, "odom", "base_link"
            t.transform.translation.x, t.transform.translation.y = x, y
            t.transform.translation.z = z
            t.transform.rotation.x, t.transform.rotation.y = qx, qy
            t.transform.rotation.z, t.transform.rotation.w = qz, qw
            broadcaster.sendTransform(t)
            time.sleep(0.02)

    def test_1_tree_is_map_odom_base_camera(self):
        parents = {name: entry["parent"]
                   for name, entry in (yaml.safe_load(self.buffer.all_frames_as_yaml()) or
                                       {}).items()}
        self.assertEqual(parents.get("odom"), "map", parents)
        self.assertEqual(parents.get("base_link"), "odom", parents)
        self.assertEqual(parents.get(CAMERA), "base_link", parents)
        for msg in self.tf.all():
            for t in msg.transforms:
                if t.child_frame_id == "base_link":
                    self.assertEqual(t.header.frame_id, "odom", "base_link's second parent")

    def sent_stamps(self):
        """Stamps of the map -> odom transforms slam_node sent (none for a frame whose odom
        lookup failed: tf then interpolates between its neighbours)."""
        return {t.header.stamp for msg in self.tf.all() for t in msg.transforms
                if t.header.frame_id == "map" and t.child_frame_id == "odom"}

    def test_2_tf_through_odom_is_slams_pose(self):
        checked = 0
        sent = self.sent_stamps()
        for pose in self.poses.all()[-15:]:
            if pose.header.stamp not in sent:
                continue
            try:
                t = self.buffer.lookup_transform("map", CAMERA, pose.header.stamp,
                                                 rospy.Duration(1.0))
            except tf2_ros.TransformException:
                continue
            np.testing.assert_allclose(matrix(t.transform), pose_of(pose.pose), atol=2e-3)
            checked += 1
        self.assertGreater(checked, 5)
        # the odometry moved (not the identity), so map -> odom is not trivial
        t = self.buffer.lookup_transform("odom", "base_link", rospy.Time(0))
        self.assertGreater(abs(t.transform.translation.x), 0.3)

    def test_3_odometry(self):
        odometry = self.odometry.all()
        self.assertGreater(len(odometry), 10)
        pose_stamps = {p.header.stamp: p for p in self.poses.all()}
        sent = self.sent_stamps()
        checked = 0
        for msg in odometry[-15:]:
            self.assertEqual(msg.header.frame_id, "map")
            self.assertEqual(msg.child_frame_id, "base_link")
            self.assertEqual(msg.pose.covariance[0], -1.0)
            self.assertEqual(msg.twist.covariance[0], -1.0)
            self.assertIn(msg.header.stamp, pose_stamps)   # same frames as slam/pose
            if msg.header.stamp not in sent:
                continue
            checked += 1
            T_base = self.buffer.lookup_transform("map", "base_link", msg.header.stamp,
                                                  rospy.Duration(1.0))
            np.testing.assert_allclose(matrix(T_base.transform), pose_of(msg.pose.pose),
                                       atol=2e-3)
        self.assertGreater(checked, 5)

    def test_4_nothing_current_for_untracked_frames(self):
        tracked = {p.header.stamp for p in self.poses.all()}
        untracked = {s.header.stamp for s in self.status.all() if s.state != "TRACKING"}
        self.assertTrue(tracked)
        sent = [t.header.stamp for msg in self.tf.all() for t in msg.transforms
                if t.header.frame_id == "map"]
        self.assertTrue(sent)
        self.assertFalse(set(sent) & untracked, "map -> odom sent for untracked frames")
        self.assertFalse(tracked & untracked)
        first = min(tracked)
        self.assertFalse({s for s in sent if s > first} - tracked,
                         "map -> odom sent for a frame without a pose")

    def test_5_save_then_reset(self):
        rospy.wait_for_service("slam/save", 10)
        answer = rospy.ServiceProxy("slam/save", Trigger)()
        self.assertTrue(answer.success, answer.message)
        folder = rospy.get_param("recorder/run_dir")
        self.assertIn(folder, answer.message)
        kfs = open(os.path.join(folder, "keyframes_tum.txt")).read().split("\n")
        self.assertGreaterEqual(len([l for l in kfs if l.strip()]), 2)
        for line in kfs:
            if line.strip():
                self.assertEqual(len(line.split()), 8)
        ply = open(os.path.join(folder, "map_points.ply")).read()
        self.assertTrue(ply.startswith("ply"))
        self.assertTrue(os.path.getsize(os.path.join(folder, "trajectory_tum.txt")) > 0)
        self.assertIn("trajectory_tum.txt", answer.message)
        if "survivors.csv" in answer.message:
            self.assertTrue(open(os.path.join(folder, "survivors.csv")).readline()
                            .startswith("id,x,y,z"))
        # reset: INITIALISING at once, a new map afterwards
        before = self.status.count()
        called = rospy.get_rostime()
        rospy.ServiceProxy("slam/reset", Empty)()
        # A frame taken before the reset may still report TRACKING just after the call: the
        # reset's own status is the first INITIALISING one stamped after the call, and from
        # there on (in arrival order) no status carries the old map.
        first = self.status.wait_for(
            lambda m: m.header.stamp >= called and m.state == "INITIALISING", 10)
        self.assertIsNotNone(first, "no INITIALISING status after slam/reset")
        self.assertEqual(first.keyframes, 0)
        after = [m for m in self.status.all() if m.header.stamp >= called]
        reset_at = next(i for i, m in enumerate(after) if m is first)
        again = self.status.wait_for(
            lambda m: m.header.stamp > called and m.state == "TRACKING" and m.keyframes >= 2,
            60)
        after = [m for m in self.status.all() if m.header.stamp >= called]
        tracked = [m for m in after[reset_at:] if m.state == "TRACKING"]
        if tracked:
            self.assertLessEqual(tracked[0].keyframes, 3, "the old map survived slam/reset")
        self.assertIsNotNone(again, "no new map after slam/reset")
        self.assertGreater(self.status.count(), before)

    def test_6_diagnostics_from_each_node(self):
        want = {"slam_node: SLAM state", "slam_node: SLAM dropped frames",
                "detector_node: detector latency", "recorder_node: recorder free disk",
                "recorder_node: recorder dropped frames"}
        deadline = time.time() + 20
        seen = {}
        while time.time() < deadline and not want <= set(seen):
            for msg in self.diagnostics.all():
                for status in msg.status:
                    seen[status.name] = status
            time.sleep(0.2)
        self.assertTrue(want <= set(seen), sorted(seen))
        self.assertEqual(seen["recorder_node: recorder free disk"].hardware_id, "rescue_vslam")
        levels = {s.level for msg in self.diagnostics.all() for s in msg.status
                  if s.name == "slam_node: SLAM state"}
        self.assertIn(0, levels)     # OK while tracking
        keys = {v.key for v in seen["detector_node: detector latency"].values}
        self.assertIn("mean ms", keys)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "rep105_tf_services_diagnostics", Rep105Test)
