#!/usr/bin/env python3
"""rostest node (camera.test): camera_node on an image folder, looping (/loop) and not (/once):
frames in sorted order as bgr8 with camera_info from the YAML, rising stamps, the rate and
frame count params, looping past the end, and ending the node when the folder ends."""

import os
import time
import unittest

import cv2
import numpy as np
import rosnode
import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image

import ros_test_common as common

FOLDER = os.path.join(common.SHARED_DATA, "kitti06_0000_0050", "image_l")


def pixels(msg):
    return np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width, 3)


class CameraTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_camera")
        cls.files = sorted(os.listdir(FOLDER))[:4]
        cls.loop_images = common.Collector("/loop/camera/image_raw", Image, buff_size=2 ** 24)
        cls.loop_infos = common.Collector("/loop/camera/camera_info", CameraInfo)
        cls.once_images = common.Collector("/once/camera/image_raw", Image, buff_size=2 ** 24)
        deadline = time.time() + 40
        while time.time() < deadline and cls.loop_images.count() < 12:
            time.sleep(0.1)
        time.sleep(3.0)   # /once: 3 frames, then its end_delay of 1 s

    def test_sorted_frames_bgr8_and_camera_info(self):
        images = self.loop_images.all()
        self.assertGreaterEqual(len(images), 12)
        first = images[0]
        self.assertEqual((first.encoding, first.width, first.height), ("bgr8", 1226, 370))
        self.assertEqual(first.header.frame_id, "camera_optical")
        # the published frames follow the sorted file names, then start again (loop, 4 frames)
        want = [cv2.imread(os.path.join(FOLDER, f)) for f in self.files]
        index = [int(np.argmin([np.abs(pixels(m).astype(int) - w).mean() for w in want]))
                 for m in images[:12]]
        self.assertEqual(index, [0, 1, 2, 3] * 3)
        self.assertEqual(np.abs(pixels(images[0]).astype(int) - want[0]).max(), 0)
        stamps = [m.header.stamp for m in images]
        self.assertEqual(stamps, sorted(stamps))
        self.assertEqual(len(set(stamps)), len(stamps))
        infos = self.loop_infos.all()
        self.assertTrue(infos)
        info = infos[-1]
        self.assertEqual((info.width, info.height), (1226, 370))
        self.assertAlmostEqual(info.K[0], 707.0912, places=3)
        self.assertAlmostEqual(info.K[2], 601.8873, places=3)
        self.assertAlmostEqual(info.K[5], 183.1104, places=3)
        # each info goes with its image (same header)
        common_stamps = set(stamps) & set(m.header.stamp for m in infos)
        self.assertGreaterEqual(len(common_stamps), 10)

    def test_params_for_the_recorder(self):
        self.assertEqual(rospy.get_param("/loop/camera/fps"), 10.0)
        self.assertEqual(rospy.get_param("/loop/camera/frame_count"), 4)
        self.assertEqual(rospy.get_param("/once/camera/fps"), 10.0)   # a folder's default

    def test_ends_with_the_folder(self):
        self.assertEqual(self.once_images.count(), 3)
        self.assertNotIn("/once/camera_node", rosnode.get_node_names())
        self.assertIn("/loop/camera_node", rosnode.get_node_names())


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_camera", CameraTest)
