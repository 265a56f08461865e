#!/usr/bin/env python3
"""rostest node (slam_kitti.test): KITTI 06 frames through camera_node and slam_node; checks
the tf map -> camera_optical (present, and moving forward with the car), slam/pose, slam/path,
slam/map_points and slam/status."""

import math
import time
import unittest

import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from sensor_msgs import point_cloud2
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

import ros_test_common as common
from rescue_vslam.msg import SlamStatus

CAMERA_FRAME = "camera_optical"


class SlamTfTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_slam_tf")
        cls.buffer = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.infos = common.Collector("camera/camera_info", CameraInfo)
        cls.poses = common.Collector("slam/pose", PoseStamped)
        cls.status = common.Collector("slam/status", SlamStatus)
        cls.paths = common.Collector("slam/path", Path)
        cls.clouds = common.Collector("slam/map_points", PointCloud2, buff_size=2 ** 24)
        # an image subscriber too: camera_node waits for slam_node and this node
        cls.images = rospy.Subscriber("camera/image_raw", Image, lambda msg: None, queue_size=1,
                                      buff_size=2 ** 24)
        # sample the transform while the sequence plays (51 frames at 5 Hz)
        cls.samples = []
        deadline = time.time() + 60
        while time.time() < deadline and not rospy.is_shutdown():
            try:
                t = cls.buffer.lookup_transform("map", CAMERA_FRAME, rospy.Time(0))
                p = t.transform.translation
                if not cls.samples or cls.samples[-1][0] != t.header.stamp:
                    cls.samples.append((t.header.stamp, p.x, p.y, p.z))
            except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                    tf2_ros.ExtrapolationException):
                pass
            if len(cls.samples) > 5 and cls.infos.count() and \
                    rospy.get_time() - cls.infos.messages[-1][0] > 3.0:
                break   # the sequence has ended
            time.sleep(0.1)

    def test_tf_present_and_moving_forward(self):
        self.assertGreater(len(self.samples), 10, "tf map -> %s missing" % CAMERA_FRAME)
        first, last = self.samples[0], self.samples[-1]
        travelled = math.sqrt(sum((a - b) ** 2 for a, b in zip(first[1:], last[1:])))
        self.assertGreater(travelled, 0.5, "the camera does not move: %r -> %r" % (first, last))
        # the car drives forward: map is x forward, y left, z up
        self.assertGreater(last[1] - first[1], 0.7 * travelled, (first, last))
        distinct = set((round(s[1], 3), round(s[2], 3), round(s[3], 3)) for s in self.samples)
        self.assertGreater(len(distinct), 5)

    def test_pose_status_path_cloud(self):
        poses = self.poses.all()
        self.assertGreater(len(poses), 10)
        stamps = set(m.header.stamp for m in self.infos.all())
        for pose in poses:
            self.assertEqual(pose.header.frame_id, "map")
            self.assertIn(pose.header.stamp, stamps)   # the pose of that image
            q = pose.pose.orientation
            self.assertAlmostEqual(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, places=4)
        states = [m.state for m in self.status.all()]
        self.assertIn("TRACKING", states)
        self.assertTrue(set(states) <= {"INITIALISING", "TRACKING", "LOST"}, set(states))
        last = self.status.last()
        self.assertGreaterEqual(last.keyframes, 2)
        self.assertGreater(last.map_points, 50)
        path = self.paths.last()
        self.assertIsNotNone(path)
        self.assertEqual(path.header.frame_id, "map")
        self.assertGreater(len(path.poses), 5)
        cloud = self.clouds.last()
        self.assertIsNotNone(cloud)
        self.assertEqual(cloud.header.frame_id, "map")
        points = list(point_cloud2.read_points(cloud, field_names=("x", "y", "z")))
        self.assertGreater(len(points), 50)
        self.assertTrue(all(math.isfinite(v) for p in points for v in p))
        # points lie mostly ahead of where the camera started (+x)
        ahead = sum(1 for p in points if p[0] > self.samples[0][1])
        self.assertGreater(ahead, 0.5 * len(points))

    def test_every_frame_is_tracked_from_the_first(self):
        """slam_node starts its BA worker before it subscribes, and waits for the first image's
        camera_info: no frame is dropped while the system is built (before, the ~0.6 s of
        frames behind the first were)."""
        image_stamps = [m.header.stamp for m in self.infos.all()]
        status_stamps = set(m.header.stamp for m in self.status.all())
        self.assertGreaterEqual(len(image_stamps), 45)
        missed = [i for i, t in enumerate(image_stamps) if t not in status_stamps]
        why = "frames without a SLAM status: %s of %d" % (missed, len(image_stamps))
        # frame 2 fell into the old node's start-up gap (measured: [0, 2]); the very first
        # message can be lost by a connection that is still being set up (seen once in CI:
        # [0] with the new node), so frame 0 is not held to it
        self.assertEqual([i for i in missed if 0 < i < 5], [], why)
        # later, a loaded machine drops some: a frame is lost when one callback outlasts two
        # 5 Hz frames. `./rescue test` ran the rostests by `make run_tests -j2 -l2` (now -j1),
        # so two could overlap. Seen in 2 of 5 suites with two BA rounds (local BA 67 ms a
        # call on the clip, 53 before): [27, 29, 30] and [44, 46, 49]; none in 5 runs of this
        # test alone, 2 of them beside two CPU hogs. More than 5 (10 %) would be a fault.
        self.assertLessEqual(len(missed), 5, why)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_slam_tf", SlamTfTest)
