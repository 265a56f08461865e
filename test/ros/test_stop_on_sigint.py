#!/usr/bin/env python3
"""rostest node (stop_on_sigint.test): each node of scripts/ is started as roslaunch starts
it, brought into a state, sent SIGINT (what roslaunch sends at Ctrl-C before escalating to
SIGKILL), and must be gone within STOP_S seconds; slam_node with no calibration at all must
end by itself with status 2 and a FATAL naming the launch args to set.

States: slam_node idle (no images) and tracking the rescue scenario (threaded: its BA worker
process solving jobs as keyframes come); camera_node playing; detector_node detecting;
planner_node, survivor_node and recorder_node with the whole pipeline flowing. STOP_S is a
bound for "stops promptly" (roslaunch escalates after 15 s), not a benchmark."""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import rospy
import rostest

HERE = os.path.dirname(os.path.realpath(__file__))
sys.path.insert(0, HERE)
from ros_test_common import Collector, PACKAGE_ROOT, SCRIPTS  # noqa: E402

from rescue_vslam.msg import DetectionArray, SlamStatus  # noqa: E402

STOP_S = 10.0
SCENARIO = os.path.join(PACKAGE_ROOT, ".cache", "scenario")


def start(node, name, *args, ns=None):
    command = [sys.executable, os.path.join(SCRIPTS, node), "__name:=" + name] + list(args)
    if ns:
        command.append("__ns:=" + ns)
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            universal_newlines=True)


def stop(proc, timeout=STOP_S):
    """SIGINT, then (seconds to exit or None, return code, output)."""
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
        return time.monotonic() - t0, proc.returncode, out
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        return None, proc.returncode, out


class StopOnSigint(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_stop_on_sigint")
        cls.tmp = tempfile.mkdtemp(prefix="stop_on_sigint_")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def assertStops(self, proc, what):
        seconds, code, out = stop(proc)
        self.assertIsNotNone(seconds, "%s still running %.0f s after SIGINT:\n%s"
                             % (what, STOP_S, out[-3000:]))
        self.assertNotIn("Traceback", out, "%s:\n%s" % (what, out[-3000:]))
        sys.stderr.write("%s stopped %.2f s after SIGINT (status %s)\n" % (what, seconds, code))
        return out

    def test_slam_node_idle(self):
        proc = start("slam_node", "slam_idle", "camera/image_raw:=/nothing/image_raw",
                     "_calibration:=" + os.path.join(SCENARIO, "calib.txt"))
        time.sleep(6.0)       # vocabulary loaded, BA worker started, waiting for images
        self.assertIsNone(proc.poll())
        self.assertStops(proc, "slam_node (idle)")

    def test_slam_node_without_calibration_ends_with_status_2(self):
        """camera_node without camera_info (K all zeros) and slam_node without ~calibration:
        one FATAL naming the launch args, then the node is gone by itself (status 2)."""
        cam = start("camera_node", "nocal_camera", "_source:=" + os.path.join(SCENARIO, "images"),
                    "_rate:=5.0", ns="nocal")
        slam = start("slam_node", "nocal_slam", ns="nocal")
        try:
            out, _ = slam.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            slam.kill()
            out, _ = slam.communicate()
            self.fail("slam_node without calibration did not end:\n" + out[-3000:])
        finally:
            self.assertStops(cam, "camera_node (playing)")
        self.assertEqual(slam.returncode, 2, out[-3000:])
        fatal = [ln for ln in out.splitlines() if "FATAL" in ln or "no calibration" in ln]
        self.assertTrue(fatal and "camera_info:=" in fatal[0] and "calibration:=" in fatal[0],
                        out[-3000:])
        self.assertNotIn("Traceback", out)

    def test_every_node_with_the_pipeline_flowing(self):
        status = Collector("pipe/slam/status", SlamStatus)
        detections = Collector("pipe/detections", DetectionArray)
        procs = [
            ("slam_node (tracking, BA worker)", start(
                "slam_node", "slam", "_calibration:=" + os.path.join(SCENARIO, "calib.txt"),
                ns="pipe")),
            ("detector_node (detecting)", start("detector_node", "detector", ns="pipe")),
            ("planner_node", start("planner_node", "planner", ns="pipe")),
            ("survivor_node", start("survivor_node", "survivors",
                                    "_calibration:=" + os.path.join(SCENARIO, "calib.txt"),
                                    ns="pipe")),
            ("recorder_node", start("recorder_node", "recorder",
                                    "_out_dir:=" + os.path.join(self.tmp, "rec"), ns="pipe")),
        ]
        camera = start("camera_node", "camera", "_source:=" + os.path.join(SCENARIO, "images"),
                       "_camera_info:=" + os.path.join(SCENARIO, "camera_info.yaml"),
                       "_rate:=4.0", "_wait_nodes:=[/pipe/slam, /pipe/detector]",
                       "_wait_timeout:=60.0", ns="pipe")
        procs.append(("camera_node (playing)", camera))
        try:
            tracking = status.wait_for(lambda m: m.state == "TRACKING" and m.keyframes >= 4,
                                       timeout=150)
            self.assertIsNotNone(tracking, "SLAM never tracked: %r" % (status.last(),))
            self.assertIsNotNone(detections.wait_for(lambda m: True, timeout=30))
            for what, proc in procs:
                self.assertIsNone(proc.poll(), "%s ended early" % what)
            for what, proc in procs:
                self.assertStops(proc, what)
        finally:
            for _, proc in procs:
                if proc.poll() is None:
                    proc.kill()
                    proc.communicate()


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "stop_on_sigint", StopOnSigint)
