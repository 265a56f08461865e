#!/usr/bin/env python3
"""rostest node (slam_new_map.test): the rescue scenario of seed 3 (100 frames: the robot walks
to frame 35, stops, turns about 120 degrees on the spot over frames 39-68 and walks on) through
survivors_pipeline.launch (camera, slam_node with camera_height_m, detector, survivor_node,
recorder) at 5 Hz, as ``./rescue demo`` plays a scenario. A monocular map cannot follow a turn
on the spot; with a camera height slam_node starts a new map chained to the old one
(``new_map_when_lost``: null, on with a camera height). Checks that slam/path goes on after
the turn and that it never runs off: in a live run a new map chained by a false floor once
put the path 71 m away in one step (docs/experiments.md, 2026-12-22).

The scenario is generated once into .cache/data/ (a few seconds) and reused."""

import json
import os
import shutil
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import Path
from sensor_msgs.msg import CameraInfo

import ros_test_common as common

SEED, FRAMES = 3, 100
TURN_END = 68               # the last frame of the turn on the spot
RATE = 5.0
LAUNCH = os.path.join(common.HERE, "survivors_pipeline.launch")


class SlamNewMapTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from rescue_vslam.scenario.generator import load
        rospy.init_node("test_slam_new_map")
        cls.scenario = load(common.scenario_dir(SEED, FRAMES))
        info = json.load(open(os.path.join(cls.scenario.path, "scenario.json")))
        cls.work = tempfile.mkdtemp(prefix="rescue_new_map_test_")
        cls.paths = common.Collector("slam/path", Path, queue_size=10, buff_size=2 ** 24)
        cls.infos = common.Collector("camera/camera_info", CameraInfo, queue_size=200)
        cls.output, _, _ = common.run_to_end(
            ["roslaunch", LAUNCH, "images:=" + os.path.join(cls.scenario.path, "images"),
             "camera_info:=" + os.path.join(cls.scenario.path, "camera_info.yaml"),
             "camera_height:=%.6f" % info["camera_height_m"],
             "out_dir:=" + os.path.join(cls.work, "out"), "rate:=%g" % RATE], 150)
        time.sleep(0.5)
        cls.frame_of = {m.header.stamp.to_nsec(): k for k, m in enumerate(cls.infos.all())}
        truth = cls.scenario.poses[:FRAMES, :3, 3]
        cls.walked = float(np.sum(np.linalg.norm(np.diff(truth, axis=0), axis=1)))

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def tail(self):
        return self.output[-4000:]

    def posed(self, path):
        """(frame, position) of each pose of a slam/path message."""
        out = []
        for pose in path.poses:
            f = self.frame_of.get(pose.header.stamp.to_nsec())
            if f is not None:
                p = pose.pose.position
                out.append((f, np.array([p.x, p.y, p.z])))
        return out

    def test_1_the_path_goes_on_after_the_turn(self):
        last = self.paths.last()
        self.assertIsNotNone(last, "no slam/path:\n" + self.tail())
        frames = [f for f, _ in self.posed(last)]
        self.assertTrue(frames and frames[0] < 39, "no pose before the turn: %s" % frames)
        after = [f for f in frames if f > TURN_END + 5]
        self.assertGreaterEqual(len(after), 5, "the map was lost for good at the turn "
                                "(frames posed: %s):\n%s" % (frames, self.tail()))

    def test_2_the_path_never_runs_off(self):
        # every path slam_node sent, not only the last: a runaway may be rebuilt away later
        paths = self.paths.all()
        self.assertTrue(paths, "no slam/path:\n" + self.tail())
        bound = 2.0 * self.walked + 1.0     # metres: the robot walked self.walked
        for path in paths:
            posed = self.posed(path)
            if len(posed) < 2:
                continue
            start = posed[0][1]
            far = max(float(np.linalg.norm(p - start)) for _, p in posed)
            self.assertLessEqual(far, bound, "a pose %.1f m from the start, the robot walked "
                                 "%.1f m: %s" % (far, self.walked, self.tail()))


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_slam_new_map", SlamNewMapTest)
