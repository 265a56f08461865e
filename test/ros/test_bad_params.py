#!/usr/bin/env python3
"""rostest node (bad_params.test): each node started with a bad private parameter exits with
status 2 and a ROS fatal error (on stderr and on /rosout) that names the parameter."""

import os
import subprocess
import sys
import threading
import time
import unittest

import rospy
import rostest
from rosgraph_msgs.msg import Log

SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.realpath(__file__)))), "scripts")
CASES = [
    # (node type, node name, param, value, words the message must contain)
    ("detector_node", "bad_detector_conf", "min_conf", "2.0", ["min_conf", "[0, 1]"]),
    ("detector_node", "bad_detector_model", "model_path", "/nonexistent/yolo.pt",
     ["model_path", "/nonexistent/yolo.pt"]),
    ("camera_node", "bad_camera_rate", "rate", "-5.0", ["rate", ">= 0"]),
    ("camera_node", "bad_camera_source", "source", "/nonexistent/video.avi",
     ["source", "/nonexistent/video.avi"]),
    ("planner_node", "bad_planner_weight", "w_path", "-1.0", ["w_path", ">= 0"]),
    ("planner_node", "bad_planner_typo", "maks", "x.png", ["maks", "unknown"]),
    ("recorder_node", "bad_recorder_grid", "nav_rows", "0", ["nav_rows", "[1, 500]"]),
    ("slam_node", "bad_slam_cloud", "cloud_every", "0", ["cloud_every", ">= 1"]),
    ("slam_node", "bad_slam_orb", "orb_features", "5", ["orb_features"]),
    ("slam_node", "bad_slam_wait", "detections_wait_s", "-0.1", ["detections_wait_s", "[0, 1]"]),
    ("survivor_node", "bad_survivor_gap", "pair_max_gap_s", "-1.0", ["pair_max_gap_s", ">= 0"]),
    ("planner_node", "bad_planner_nav", "nav_cols", "30000", ["nav_cols", "[1, 500]"]),
    ("detector_node", "bad_detector_hash", "model_sha256", "a" * 64,
     ["model_sha256", "a" * 64, "refused before loading"]),
]


class BadParamTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_bad_params")
        cls.lock = threading.Lock()
        cls.logs = []
        rospy.Subscriber("/rosout", Log, cls.on_log, queue_size=200)  # no rosout node in rostest
        time.sleep(1.0)
        cls.runs = {}
        for first in range(0, len(CASES), 3):   # three at a time: they fail independently
            procs = {}
            for node, name, param, value, _ in CASES[first:first + 3]:
                procs[name] = subprocess.Popen(
                    # the node's script itself (what rosrun/roslaunch start)
                    [sys.executable, os.path.join(SCRIPTS, node), "__name:=" + name,
                     "_%s:=%s" % (param, value)],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
            for name, proc in procs.items():
                try:
                    out, err = proc.communicate(timeout=90)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    out, err = proc.communicate()
                cls.runs[name] = (proc.returncode, out + err)
        time.sleep(2.0)

    @classmethod
    def on_log(cls, msg):
        with cls.lock:
            cls.logs.append(msg)

    def check(self, index):
        node, name, param, value, words = CASES[index]
        code, output = self.runs[name]
        full = "/%s/%s" % (name, param)
        self.assertEqual(code, 2, "%s %s:=%s exited %r:\n%s" % (node, param, value, code, output))
        fatal = [line for line in output.splitlines() if "[FATAL]" in line]
        self.assertTrue(fatal, "no ROS fatal error from %s:\n%s" % (name, output))
        for word in [full] + words:
            self.assertIn(word, fatal[0])
        with self.lock:
            logs = [m for m in self.logs if m.name == "/" + name and m.level == Log.FATAL]
        with self.lock:
            seen = [(m.name, m.level, m.msg[:60]) for m in self.logs]
        self.assertTrue(logs, "no FATAL on /rosout from /%s (seen: %r)\n%s" % (name, seen, output))
        self.assertIn(full, logs[0].msg)

    def test_detector_min_conf(self):
        self.check(0)

    def test_detector_model_path(self):
        self.check(1)

    def test_camera_rate(self):
        self.check(2)

    def test_camera_source(self):
        self.check(3)

    def test_planner_weight(self):
        self.check(4)

    def test_planner_unknown_param(self):
        self.check(5)

    def test_recorder_grid_size(self):
        self.check(6)

    def test_slam_cloud_every(self):
        self.check(7)

    def test_slam_library_param(self):
        self.check(8)

    def test_slam_detections_wait(self):
        self.check(9)

    def test_survivor_pair_gap(self):
        self.check(10)

    def test_planner_grid_too_large(self):
        self.check(11)

    def test_detector_model_hash(self):
        self.check(12)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_bad_params", BadParamTest)
