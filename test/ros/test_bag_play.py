#!/usr/bin/env python3
"""rostest node (bag_play.test): the stack on a bag instead of camera_node, as a team with its
own driver runs it. Two bags of the rescue scenario's first 60 frames (DESIGN §6) are written with
the rosbag API into a temporary folder: Image + CameraInfo, and CompressedImage (JPEG, as
image_transport's compressed transport sends it) + CameraInfo, each frame stamped with its
bag time. For each, this node starts
``roslaunch rescue_vslam rescue.launch camera:=false image_topic:=/cam/image_raw
camera_info_topic:=/cam/camera_info use_sim_time:=true [compressed:=true]`` on this master
(the .test sets /use_sim_time), waits until the detector, SLAM and the recorder subscribe, then
``rosbag play --clock``; it checks ``detections`` and ``slam/pose`` (stamped with bag time:
the header of each image kept), that no camera_node ran, and the recorder's files after
SIGINT. The bag is written before anything plays it, so nothing races."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

import cv2
import rosbag
import rosgraph
import rospy
import rostest
import yaml
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header

import ros_test_common as common
from rescue_vslam.msg import DetectionArray
from rescue_vslam_ros import images

SCENARIO = os.path.join(common.PACKAGE_ROOT, ".cache", "scenario")
FRAMES = 60       # the first person comes into view at frame 46
FPS = 10.0
PLAY_RATE = 0.5          # 5 Hz: on the 2-core machine SLAM then sees nearly every frame
RAW_START = 1000.0       # bag times (s); the compressed bag comes later, so that /clock
COMPRESSED_START = 2000.0  # never moves backwards between the two runs
FRAME_ID = "bag_camera"
TOPIC = "/cam/image_raw"
INFO_TOPIC = "/cam/camera_info"


def camera_info(path, stamp):
    with open(path) as handle:
        data = yaml.safe_load(handle)
    info = CameraInfo(header=Header(stamp=stamp, frame_id=FRAME_ID))
    info.width, info.height = data["image_width"], data["image_height"]
    info.distortion_model = data["distortion_model"]
    info.K = data["camera_matrix"]["data"]
    info.D = data["distortion_coefficients"]["data"]
    info.R = data["rectification_matrix"]["data"]
    info.P = data["projection_matrix"]["data"]
    return info


def write_bag(path, start, compressed):
    """The first FRAMES scenario images at FPS from bag time ``start``: (stamps, bytes)."""
    names = sorted(os.listdir(os.path.join(SCENARIO, "images")))[:FRAMES]
    stamps = []
    with rosbag.Bag(path + ".tmp", "w") as bag:
        for index, name in enumerate(names):
            stamp = rospy.Time.from_sec(start + index / FPS)
            frame = cv2.imread(os.path.join(SCENARIO, "images", name), cv2.IMREAD_COLOR)
            header = Header(seq=index, stamp=stamp, frame_id=FRAME_ID)
            if compressed:
                bag.write(TOPIC + "/compressed", images.compressed_msg(frame, header, "jpeg"),
                          stamp)
            else:
                bag.write(TOPIC, images.image_msg(frame, header), stamp)
            bag.write(INFO_TOPIC, camera_info(os.path.join(SCENARIO, "camera_info.yaml"), stamp),
                      stamp)
            stamps.append(stamp)
    os.rename(path + ".tmp", path)
    return stamps


def subscribers(topic):
    """The nodes subscribed to ``topic`` on this master."""
    state = rosgraph.Master("/test_bag_play").getSystemState()
    for name, nodes in state[1]:
        if name == topic:
            return set(nodes)
    return set()


class BagPlayTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_bag_play")
        cls.work = tempfile.mkdtemp(prefix="rescue_bag_play_")
        cls.detections = common.Collector("detections", DetectionArray)
        cls.poses = common.Collector("slam/pose", PoseStamped)
        cls.runs = {}
        for kind, start in (("raw", RAW_START), ("compressed", COMPRESSED_START)):
            cls.runs[kind] = cls.run_bag(kind, start)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    @classmethod
    def run_bag(cls, kind, start):
        bag = os.path.join(cls.work, kind + ".bag")
        stamps = write_bag(bag, start, kind == "compressed")
        out = os.path.join(cls.work, "out_" + kind)
        first_detection, first_pose = cls.detections.count(), cls.poses.count()
        args = ["roslaunch", "rescue_vslam", "rescue.launch", "camera:=false",
                "image_topic:=" + TOPIC, "camera_info_topic:=" + INFO_TOPIC,
                "use_sim_time:=true", "out_dir:=" + out, "base_frame:=", "nice:=0",
                "calibration:=" + os.path.join(SCENARIO, "calib.txt"),
                "compressed:=%s" % ("true" if kind == "compressed" else "false")]
        log = open(os.path.join(cls.work, kind + ".log"), "w")
        launch = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        # the stack is ready once the detector (model loaded), SLAM and the recorder take
        # the images (the decoder's output with compressed:=true)
        wanted = {"/detector_node", "/slam_node", "/recorder_node"}
        topic = "/camera/image_decoded" if kind == "compressed" else TOPIC
        deadline = time.time() + 90
        while time.time() < deadline and not wanted <= subscribers(topic):
            time.sleep(0.2)
        ready = wanted <= subscribers(topic)
        decoder = "/image_decompressor" in subscribers(TOPIC + "/compressed")
        played = None
        if ready:
            played = subprocess.run(["rosbag", "play", "--clock", "-q", "-r", str(PLAY_RATE),
                                     bag], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    universal_newlines=True, timeout=120)
            time.sleep(4.0)   # the last frames through the detector and the recorder
        launch.send_signal(signal.SIGINT)
        try:
            launch.wait(timeout=40)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
        log.close()
        with open(os.path.join(cls.work, kind + ".log")) as handle:
            output = handle.read()
        return dict(stamps=stamps, out=out, ready=ready, decoder=decoder, played=played,
                    output=output, returncode=launch.returncode,
                    detections=cls.detections.all()[first_detection:],
                    poses=cls.poses.all()[first_pose:])

    def check_run(self, kind):
        run = self.runs[kind]
        tail = run["output"][-4000:]
        self.assertTrue(run["ready"], "the stack never subscribed:\n" + tail)
        self.assertEqual(run["played"].returncode, 0, run["played"].stdout)
        # no camera_node: roslaunch's list of the nodes it starts
        self.assertNotIn("camera_node (rescue_vslam/camera_node)", run["output"])
        stamps = set(s.to_nsec() for s in run["stamps"])
        # detections: one per image the detector took, each with its image's header (bag time)
        self.assertGreaterEqual(len(run["detections"]), FRAMES // 4, tail)
        for msg in run["detections"]:
            self.assertIn(msg.header.stamp.to_nsec(), stamps)
            self.assertEqual(msg.header.frame_id, FRAME_ID)
            self.assertEqual((msg.image_width, msg.image_height), (640, 480))
        people = [m for m in run["detections"] if m.detections]
        self.assertGreater(len(people), 0, "no person detected in %d frames of the scenario"
                           % len(run["detections"]))
        # SLAM initialises on the scenario and tracks: poses stamped with bag times
        self.assertGreater(len(run["poses"]), 5, tail)
        for msg in run["poses"]:
            self.assertIn(msg.header.stamp.to_nsec(), stamps)
        # the recorder's run folder, finished on SIGINT
        latest = os.path.join(run["out"], "latest")
        with open(os.path.join(latest, "recommendations.csv")) as handle:
            rows = list(csv.reader(handle))
        self.assertEqual(rows[0][:3], ["frame", "rank", "sector"])
        self.assertGreater(len(rows), 1)
        capture = cv2.VideoCapture(os.path.join(latest, "annotated.mp4"))
        frames = 0
        while capture.read()[0]:
            frames += 1
        capture.release()
        self.assertGreater(frames, FRAMES // 4)
        with open(os.path.join(latest, "trajectory_tum.txt")) as handle:
            poses = [line for line in handle if line.strip() and not line.startswith("#")]
        self.assertGreater(len(poses), 5)
        return run

    def test_raw_bag(self):
        run = self.check_run("raw")
        self.assertFalse(run["decoder"])

    def test_compressed_bag(self):
        run = self.check_run("compressed")
        self.assertTrue(run["decoder"], run["output"][-4000:])


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_bag_play", BagPlayTest, sys.argv)
