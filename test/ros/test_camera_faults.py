#!/usr/bin/env python3
"""rostest node (camera_faults.test): camera_node with use_sim_time and a /clock this test
publishes. A jump of the clock backwards (what `rosbag play --clock -l` does at each loop)
must not end the node: it goes on publishing, stamped with the new time. SIGINT must stop it
in each state: waiting for subscribers, publishing, sim time stopped (a paused bag), and
after the end of its source. (Waits below are hang guards, not timing claims.)"""

import os
import signal
import subprocess
import sys
import threading
import time
import unittest

import rosgraph
import rospy
import rostest
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image

import ros_test_common as common

FOLDER = os.path.join(common.SHARED_DATA, "kitti06_0000_0050", "image_l")
STOP_GUARD_S = 20.0


class SimClock(object):
    """/clock at 10x real time steps of 0.02 s; ``set`` jumps it, ``paused`` stops it."""

    def __init__(self, start=1000.0):
        self.now = start
        self.paused = False
        self.lock = threading.Lock()
        self.pub = rospy.Publisher("/clock", Clock, queue_size=10)
        thread = threading.Thread(target=self.run)
        thread.daemon = True
        thread.start()

    def set(self, seconds):
        with self.lock:
            self.now = seconds

    def run(self):
        while not rospy.core.is_shutdown():
            with self.lock:
                if not self.paused:
                    self.now += 0.02
                stamp = rospy.Time.from_sec(self.now)
            self.pub.publish(Clock(clock=stamp))
            time.sleep(0.02)


def start_camera(ns, **params):
    args = [sys.executable, os.path.join(common.SCRIPTS, "camera_node"), "__name:=camera_node",
            "__ns:=/" + ns, "_source:=" + FOLDER, "_rate:=10.0"]
    args += ["_%s:=%s" % (k, v) for k, v in params.items()]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            universal_newlines=True)


def advertised(topic):
    try:
        pubs, _, _ = rosgraph.Master("/test_camera_faults").getSystemState()
    except Exception:
        return False
    return any(name == topic for name, _ in pubs)


def wait_until(condition, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


class CameraFaultsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_camera_faults")
        cls.clock = SimClock()
        time.sleep(0.5)

    def setUp(self):
        self.clock.paused = False
        self.procs = []

    def tearDown(self):
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()

    def start(self, ns, **params):
        proc = start_camera(ns, **params)
        self.procs.append(proc)
        return proc

    def assert_stops_on_sigint(self, proc, state):
        self.assertIsNone(proc.poll(), "camera_node ended by itself %s:\n%s"
                          % (state, proc.communicate()[0] if proc.poll() is not None else ""))
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=STOP_GUARD_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            self.fail("camera_node did not stop on SIGINT %s:\n%s" % (state, out))
        self.assertEqual(proc.returncode, 0, out)
        self.assertNotIn("Traceback", out)
        return out

    def test_time_moving_backwards_does_not_end_the_node(self):
        images = common.Collector("/jump/camera/image_raw", Image, buff_size=2 ** 24)
        proc = self.start("jump", max_frames=50, wait_subscribers=1)
        self.assertTrue(wait_until(lambda: images.count() >= 8 or proc.poll() is not None, 60),
                        "no frames from camera_node")
        before = images.count()
        last_before = images.all()[-1].header.stamp
        self.clock.set(100.0)                          # the bag starts its next loop
        self.assertTrue(wait_until(lambda: images.count() >= before + 8
                                   or proc.poll() is not None, 60))
        self.assertIsNone(proc.poll(), "camera_node ended at the time jump:\n%s"
                          % (proc.communicate()[0] if proc.poll() is not None else ""))
        after = images.all()[before + 1:]
        self.assertTrue(after, "no frames after the jump")
        self.assertLess(after[-1].header.stamp, last_before)   # stamped with the new time
        self.assertGreater(after[-1].header.stamp.to_sec(), 100.0)
        out = self.assert_stops_on_sigint(proc, "while publishing after a time jump")
        self.assertIn("moved backwards", out)

    def test_sigint_while_waiting_for_subscribers(self):
        proc = self.start("waiting", wait_nodes="[/nobody]", wait_timeout=600.0)
        self.assertTrue(wait_until(lambda: advertised("/waiting/camera/image_raw"), 60))
        time.sleep(1.0)
        self.assert_stops_on_sigint(proc, "while waiting for subscribers")

    def test_sigint_while_sim_time_is_stopped(self):
        images = common.Collector("/paused/camera/image_raw", Image, buff_size=2 ** 24)
        proc = self.start("paused", wait_subscribers=1, loop="true")
        self.assertTrue(wait_until(lambda: images.count() >= 2, 60))
        self.clock.paused = True                      # a paused bag: rate.sleep never ends
        time.sleep(1.5)
        stuck = images.count()
        time.sleep(1.0)
        self.assertLessEqual(images.count(), stuck + 1)
        self.assert_stops_on_sigint(proc, "while sim time is stopped")

    def test_sigint_after_the_end(self):
        images = common.Collector("/ended/camera/image_raw", Image, buff_size=2 ** 24)
        proc = self.start("ended", max_frames=2, wait_subscribers=1, end_delay=600.0)
        self.assertTrue(wait_until(lambda: images.count() >= 2, 60))
        time.sleep(1.0)
        self.assert_stops_on_sigint(proc, "after the end of its source (end_delay)")


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_camera_faults", CameraFaultsTest)
