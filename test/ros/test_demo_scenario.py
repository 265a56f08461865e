#!/usr/bin/env python3
"""rostest node (demo_csv.test): ``./rescue demo`` itself on the first frames of its default
input, the rescue scenario that setup makes in .cache/scenario (DESIGN §6), on a master of its
own: the scenario's images at its fps with its camera_info and calib.txt, slam_node made metric
by its camera height, and the run ending by itself with the recorder's files."""

import json
import os
import re
import shutil
import tempfile
import unittest

import cv2
import rostest

import ros_test_common as common
from rescue_vslam.io.outputs import reference_indices

FRAMES = 40
SCENARIO = os.path.join(common.PACKAGE_ROOT, ".cache", "scenario")


class DemoScenarioTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="rescue_demo_scenario_")
        cls.out = os.path.join(cls.work, "out")
        with open(os.path.join(SCENARIO, "scenario.json")) as handle:
            cls.info = json.load(handle)
        env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % common.free_port())
        cls.output, cls.ended_by_itself, cls.returncode = common.run_to_end(
            [os.path.join(common.PACKAGE_ROOT, "rescue"), "demo", "max_frames:=%d" % FRAMES,
             "out_dir:=" + cls.out], 200, env)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def log_time(self, pattern):
        found = re.search(r"\[INFO\] \[([\d.]+)\]: " + pattern, self.output)
        self.assertIsNotNone(found, "no %r in:\n%s" % (pattern, self.output[-3000:]))
        return float(found.group(1))

    def test_1_plays_the_scenario_at_its_rate_and_ends(self):
        self.assertTrue(self.ended_by_itself, self.output[-3000:])
        self.assertEqual(self.returncode, 0, self.output[-3000:])
        images = os.path.join(SCENARIO, "images")
        # the rate ./rescue demo gave camera_node: the scenario's fps or slower (half speed,
        # so that SLAM on 2 cores sees every frame), never faster
        rate = float(re.search(r"/camera_node/rate: ([\d.]+)", self.output.split("NODES")[0])
                     .group(1))
        self.assertTrue(0 < rate <= self.info["fps"], rate)
        start = self.log_time(re.escape("camera_node: %s at %.1f Hz (%d frames)"
                                        % (images, rate, FRAMES)))
        end = self.log_time(re.escape("camera_node: end of %s after %d frames" % (images, FRAMES)))
        # FRAMES periods at that rate (5 Hz: 8 s), not faster; slower only under load
        self.assertGreaterEqual(end - start, 0.95 * FRAMES / rate)
        self.assertLess(end - start, 2.0 * FRAMES / rate)
        self.assertIn("REQUIRED process [camera_node", self.output)

    def test_2_slam_gets_the_calibration_and_the_camera_height(self):
        summary = self.output.split("NODES")[0]   # roslaunch's list of the params it sets
        self.assertRegex(summary, r"/slam_node/camera_height_m: %s\b"
                         % re.escape(repr(self.info["camera_height_m"])))
        self.assertIn("slam_node: camera PinholeCamera(fx=500.000, fy=500.000, cx=319.500, "
                      "cy=239.500, size=640x480", self.output)

    def test_3_the_recorder_files(self):
        found = re.search(r"recorder_node: (\d+) frame\(s\) recorded of (\d+) images", self.output)
        self.assertIsNotNone(found, self.output[-3000:])
        recorded, seen = int(found.group(1)), int(found.group(2))
        self.assertEqual(seen, FRAMES)
        self.assertGreater(recorded, 0)
        with open(os.path.join(self.out, "latest", "recommendations.csv")) as handle:
            self.assertTrue(handle.readline().startswith("frame,rank,sector,"))
        capture = cv2.VideoCapture(os.path.join(self.out, "latest", "annotated.mp4"))
        count = 0
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            if count == 0:   # the frame and its plan side by side
                self.assertEqual(frame.shape[:2], (self.info["height"], 2 * self.info["width"]))
            count += 1
        capture.release()
        self.assertEqual(count, recorded)
        self.assertEqual(len(os.listdir(os.path.join(self.out, "latest", "reference"))),
                         len(reference_indices(FRAMES)))


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_demo_scenario", DemoScenarioTest)
