#!/usr/bin/env python3
"""rostest node (recorder.test): recorder_node, started and stopped here as a process of its
own, fed with synthetic frames (an image, its detections, the planner's recommendations and
occupancy, all with the image's stamp), and stopped in the ways a robot stops it:

- SIGKILL mid-run (roslaunch's last resort, a power cut): its run folder keeps a CSV of whole
  rows up to the last frames it reported, and annotated.mkv plays up to its last seconds;
- SIGTERM after the images changed size mid-stream: the run is finished (annotated.mp4 and
  annotated-001.mp4, one segment per size, as many frames as recorded, the CSV alike), in a new
  run folder beside the killed run's, whose files are left as they were;
- SIGHUP (an ssh session that drops): finished like SIGTERM.
"""

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import cv2
import numpy as np
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import Image
from std_msgs.msg import Header, UInt32

import ros_test_common as common
from output_checks import read_csv, textured, video_frames
from rescue_vslam.detection.detector import Detection
from rescue_vslam.io.outputs import CSV_HEADER
from rescue_vslam.msg import DetectionArray, RecommendationArray
from rescue_vslam.params.loader import load_config
from rescue_vslam.planning.occupancy import build_occupancy
from rescue_vslam.planning.plan import plan_frame
from rescue_vslam_ros import conversions, images

RATE_HZ = 20.0


def digest(folder):
    out = {}
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name)
        if os.path.isfile(path):
            with open(path, "rb") as handle:
                out[name] = hashlib.sha256(handle.read()).hexdigest()
    return out


class Feeder(object):
    """Publishes frames to the recorder's four inputs at RATE_HZ."""

    def __init__(self):
        self.config = load_config()
        self.pubs = {
            "image": rospy.Publisher("camera/image_raw", Image, queue_size=100),
            "detections": rospy.Publisher("detections", DetectionArray, queue_size=100),
            "recommendations": rospy.Publisher("planner/recommendations", RecommendationArray,
                                               queue_size=100),
            "occupancy": rospy.Publisher("planner/occupancy", OccupancyGrid, queue_size=100),
        }
        self.counts = {}    # recorder node name -> frames it reported recorded
        self.lock = threading.Lock()
        self.current = None
        rospy.Subscriber("recorder/frames", UInt32, self.on_count, queue_size=100)
        self.occupancy = build_occupancy(None, self.config.nav_rows, self.config.nav_cols)

    def connected(self, timeout=60.0):
        """The current recorder subscribes to the four inputs (the master says so) and our
        publishers have connections (an earlier, killed recorder's may linger: so both)."""
        import rosgraph
        master = rosgraph.Master(rospy.get_name())
        topics = [p.resolved_name for p in self.pubs.values()]
        deadline = time.time() + timeout
        while time.time() < deadline:
            subscribers = dict(master.getSystemState()[1])
            if all("/" + self.current in subscribers.get(t, []) for t in topics) and \
                    all(p.get_num_connections() > 0 for p in self.pubs.values()):
                time.sleep(1.0)   # (the connections of the new subscriber come up)
                return True
            time.sleep(0.1)
        return False

    def publish(self, index, width, height):
        frame = textured(width, height, index)
        header = Header(stamp=rospy.Time.now(), frame_id="camera")
        x = 40 + (index * 7) % max(1, width - 120)
        dets = [Detection(0, "person", 0.9, x, height * 0.3, x + 60, height * 0.9, x + 30,
                          height * 0.6),
                Detection(0, "person", 0.6, 10, 10, 50, 90, 30, 50)]
        plan = plan_frame(dets, width, height, self.config, occupancy=self.occupancy)
        grid = OccupancyGrid(header=header)
        grid.info.width, grid.info.height = self.config.nav_cols, self.config.nav_rows
        grid.info.resolution = 0.1
        grid.data = [0] * (self.config.nav_cols * self.config.nav_rows)
        self.pubs["detections"].publish(conversions.detection_array_msg(
            header, width, height, dets, self.config))
        self.pubs["recommendations"].publish(conversions.recommendation_array_msg(header, plan))
        self.pubs["occupancy"].publish(grid)
        self.pubs["image"].publish(images.image_msg(frame, header, "bgr8"))

    def on_count(self, msg):
        caller = msg._connection_header.get("callerid", "")
        with self.lock:
            self.counts[caller.lstrip("/")] = msg.data

    def count(self):
        with self.lock:
            return self.counts.get(self.current, 0)

    def wait_count(self, at_least, timeout):
        deadline = time.time() + timeout
        while time.time() < deadline and self.count() < at_least:
            time.sleep(0.02)
        return self.count()


class RecorderTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_recorder")
        cls.work = tempfile.mkdtemp(prefix="rescue_recorder_test_")
        cls.out = os.path.join(cls.work, "out")
        cls.feeder = Feeder()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def start(self, name, out=None):
        env = dict(os.environ)
        log = open(os.path.join(self.work, name + ".log"), "w")
        proc = subprocess.Popen(
            [sys.executable, os.path.join(common.SCRIPTS, "recorder_node"), "__name:=" + name,
             "_out_dir:=" + (out or self.out), "_fps:=10.0", "_save_every_s:=0.0"],
            env=env, stdout=log, stderr=subprocess.STDOUT)
        self.feeder.current = name
        self.assertTrue(self.feeder.connected(), "recorder %s did not subscribe" % name)
        return proc, log

    def run_folder(self, before):
        made = sorted(set(os.listdir(self.out)) - set(before) - {"latest"})
        self.assertEqual(len(made), 1, made)
        return os.path.join(self.out, made[0])

    def log_text(self, name):
        with open(os.path.join(self.work, name + ".log")) as handle:
            return handle.read()

    def stop(self, proc, sig, timeout=15.0):
        os.kill(proc.pid, sig)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            self.fail("recorder did not stop within %.0f s of %s" % (timeout, sig))

    def test_1_kill_9_mid_run_leaves_a_readable_record(self):
        before = os.listdir(self.out) if os.path.isdir(self.out) else []
        proc, _ = self.start("rec_kill")
        stop = threading.Event()
        published = [0]

        def feed():
            while not stop.is_set() and not rospy.is_shutdown():
                self.feeder.publish(published[0], 480, 360)
                published[0] += 1
                time.sleep(1.0 / RATE_HZ)

        thread = threading.Thread(target=feed)
        thread.start()
        try:
            reported = self.feeder.wait_count(80, 90)
            proc.send_signal(signal.SIGKILL)     # mid-run: frames are still coming
            proc.wait(10)
        finally:
            stop.set()
            thread.join()
        self.assertGreaterEqual(reported, 80, "the recorder recorded too little")
        folder = self.run_folder(before)
        self.__class__.killed = (folder, digest(folder))
        self.assertEqual(os.path.realpath(os.path.join(self.out, "latest")), folder)
        text, header, rows = read_csv(os.path.join(folder, "recommendations.csv"))
        self.assertEqual(header, CSV_HEADER)
        self.assertTrue(text.endswith("\n"))
        self.assertTrue(all(len(r) == len(CSV_HEADER) for r in rows))     # whole rows only
        frames = sorted(set(int(r[0]) for r in rows))
        # every frame the recorder reported before the kill is in the CSV (2 persons each)
        self.assertEqual(frames[:reported], list(range(reported)))
        self.assertLessEqual(frames[-1], published[0])
        # the crash-safe video plays up to its last seconds; there was no clean end
        self.assertFalse(os.path.exists(os.path.join(folder, "annotated.mp4")))
        count, size = video_frames(os.path.join(folder, "annotated.mkv"))
        self.assertEqual(size, (2 * 480, 360))
        self.assertGreater(count, 0)
        self.assertLessEqual(count, len(frames))
        self.assertGreaterEqual(count, reported - 40, "more than 2 s at 20 fps lost")
        print("after SIGKILL: %d frame(s) reported, %d in the CSV, %d play in annotated.mkv"
              % (reported, len(frames), count))

    def test_2_sigterm_after_a_size_change_finishes_two_segments(self):
        before = os.listdir(self.out)
        proc, _ = self.start("rec_term")
        for index in range(30):
            if index < 15:
                self.feeder.publish(index, 480, 360)
            else:
                self.feeder.publish(index, 320, 240)
            time.sleep(1.0 / RATE_HZ)
        got = self.feeder.wait_count(30, 60)
        self.assertEqual(got, 30)
        self.assertEqual(self.stop(proc, signal.SIGTERM), 0)
        folder = self.run_folder(before)
        self.assertEqual(os.path.realpath(os.path.join(self.out, "latest")), folder)
        names = set(os.listdir(folder))
        self.assertIn("annotated.mp4", names)
        self.assertIn("annotated-001.mp4", names)
        self.assertFalse([n for n in names if n.endswith(".mkv") or n.startswith(".")], names)
        first = video_frames(os.path.join(folder, "annotated.mp4"))
        second = video_frames(os.path.join(folder, "annotated-001.mp4"))
        self.assertEqual(first, (15, (960, 360)))
        self.assertEqual(second, (15, (640, 240)))
        _, _, rows = read_csv(os.path.join(folder, "recommendations.csv"))
        self.assertEqual(sorted(set(int(r[0]) for r in rows)), list(range(30)))
        log = self.log_text("rec_term")
        self.assertIn("new video segment", log)
        self.assertIn("video annotated.mp4, annotated-001.mp4 (30 frame(s))", log)
        # the killed run's folder is as the kill left it
        killed = getattr(self, "killed", None)
        self.assertIsNotNone(killed, "test_1 did not run")
        self.assertEqual(digest(killed[0]), killed[1])

    def test_3_sighup_finishes_the_run(self):
        before = os.listdir(self.out)
        proc, _ = self.start("rec_hup")
        for index in range(10):
            self.feeder.publish(index, 320, 240)
            time.sleep(1.0 / RATE_HZ)
        self.assertEqual(self.feeder.wait_count(10, 60), 10)
        self.assertEqual(self.stop(proc, signal.SIGHUP), 0)
        folder = self.run_folder(before)
        self.assertEqual(video_frames(os.path.join(folder, "annotated.mp4")), (10, (640, 240)))
        self.assertFalse(os.path.exists(os.path.join(folder, "annotated.mkv")))
        self.assertIn("recorder_node: 10 frame(s) recorded", self.log_text("rec_hup"))


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_recorder", RecorderTest)
