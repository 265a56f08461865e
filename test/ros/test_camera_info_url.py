#!/usr/bin/env python3
"""rostest node (camera_info_url.test): set_camera_info writes the calibration to
camera_info_url's file and camera/camera_info carries it from then on (scaled to the frames
when it is for another size of the same aspect ratio); a bad one is refused, nothing
changes."""

import os
import unittest

import rospy
import rostest
import yaml
from sensor_msgs.msg import CameraInfo
from sensor_msgs.srv import SetCameraInfo

import ros_test_common as common

W, H = 1226, 370     # the KITTI frames


def calibration(width, height, fx):
    info = CameraInfo(width=width, height=height, distortion_model="plumb_bob")
    info.K = [fx, 0, width / 2.0, 0, fx, height / 2.0, 0, 0, 1]
    info.D = [0.01, 0.0, 0.0, 0.0, 0.0]
    info.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    info.P = [fx, 0, width / 2.0, 0, 0, fx, height / 2.0, 0, 0, 0, 1, 0]
    return info


class CameraInfoUrlTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_camera_info_url")
        cls.path = rospy.get_param("calibration_file")
        cls.infos = common.Collector("camera/camera_info", CameraInfo)
        rospy.wait_for_service("camera/set_camera_info", 30)
        cls.set = rospy.ServiceProxy("camera/set_camera_info", SetCameraInfo)
        cls.infos.wait_for(lambda m: True, 30)

    def after(self, stamp, fx, timeout=10):
        return self.infos.wait_for(lambda m: m.header.stamp > stamp and m.K[0] == fx, timeout)

    def test_set_camera_info(self):
        answer = self.set(calibration(W, H, 650.0))
        self.assertTrue(answer.success, answer.status_message)
        self.assertIn(self.path, answer.status_message)
        now = rospy.Time.now()
        msg = self.after(now, 650.0)
        self.assertIsNotNone(msg, "camera/camera_info does not carry the new calibration")
        self.assertEqual((msg.width, msg.height), (W, H))
        self.assertEqual(list(msg.D), [0.01, 0.0, 0.0, 0.0, 0.0])
        data = yaml.safe_load(open(self.path))
        self.assertEqual(data["camera_matrix"]["data"][0], 650.0)
        self.assertEqual((data["image_width"], data["image_height"]), (W, H))
        # half the size, same aspect ratio: in use at the frames' size (K doubled)
        answer = self.set(calibration(W // 2, H // 2, 300.0))
        self.assertTrue(answer.success, answer.status_message)
        msg = self.after(rospy.Time.now(), 600.0)
        self.assertIsNotNone(msg, "a half-size calibration not scaled to the frames")
        self.assertEqual((msg.width, msg.height), (W, H))
        written = open(self.path).read()
        # refused: another aspect ratio, and a focal length of 0; nothing changes
        for bad in (calibration(640, 480, 500.0), calibration(W, H, 0.0)):
            answer = self.set(bad)
            self.assertFalse(answer.success)
            self.assertTrue(answer.status_message)
        self.assertEqual(open(self.path).read(), written)
        stamp = rospy.Time.now()
        msg = self.infos.wait_for(lambda m: m.header.stamp > stamp, 10)
        self.assertEqual(msg.K[0], 600.0)
        self.assertTrue(os.path.isfile(self.path))


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "camera_set_camera_info", CameraInfoUrlTest)
