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
SIGINT. The bag is written before anything plays it, so nothing races.

The second run (compressed) is also the REP-105 robot of issue 22's "done when": this node is
its wheel odometry (odom -> base_link on tf, in bag time) and its URDF (a static base_link ->
camera), the stack runs with ``odom_frame:=odom base_frame:=base_link``; it checks
``detections/vision`` (vision_msgs, the image's stamps), the tf tree map -> odom -> base_link
(base_link never a child of map) and both services, ``slam/save`` (the map's files in the
run's folder) and ``slam/reset`` (SLAM back to INITIALISING)."""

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
import tf2_ros
import threading
import yaml
from geometry_msgs.msg import PoseStamped, TransformStamped
from std_srvs.srv import Empty, Trigger
from tf2_msgs.msg import TFMessage
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Header

import ros_test_common as common
from rescue_vslam.msg import DetectionArray, SlamStatus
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
        cls.tf = common.Collector("/tf", TFMessage, queue_size=2000)
        cls.status = common.Collector("slam/status", SlamStatus, queue_size=500)
        try:
            from vision_msgs.msg import Detection2DArray
            cls.vision = common.Collector("detections/vision", Detection2DArray)
        except ImportError:
            cls.vision = None
        cls.services = {}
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
        robot = kind == "compressed"   # the REP-105 robot: wheel odometry and a URDF
        if robot:
            args[args.index("base_frame:=")] = "base_frame:=base_link"
            args.append("odom_frame:=odom")
            cls.start_odometry()
        first_tf, first_status = cls.tf.count(), cls.status.count()
        first_vision = cls.vision.count() if cls.vision is not None else 0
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
            player = subprocess.Popen(["rosbag", "play", "--clock", "-q", "-r", str(PLAY_RATE),
                                       bag], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      universal_newlines=True)
            if robot:
                # the services while the robot runs: the bag's first 45 frames played
                time.sleep(0.75 * FRAMES / FPS / PLAY_RATE)
                cls.services = cls.call_services()
            try:
                said, _ = player.communicate(timeout=120)
            except subprocess.TimeoutExpired:
                player.kill()
                said, _ = player.communicate()
            played = subprocess.CompletedProcess(player.args, player.returncode, said)
            time.sleep(4.0)   # the last frames through the detector and the recorder
            if robot:
                # the bag has ended: ROS time stands still, and slam_node still answers
                # (its tf wait for the last image's odometry once ran in ROS time, for ever)
                cls.services["late_save"] = cls.timed_call("slam/save", Trigger, 20.0)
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
                    poses=cls.poses.all()[first_pose:], tf=cls.tf.all()[first_tf:],
                    status=cls.status.all()[first_status:],
                    vision=cls.vision.all()[first_vision:] if cls.vision is not None else None)

    @classmethod
    def start_odometry(cls):
        """odom -> base_link at 20 Hz in ROS (bag) time, a slow drive forward; a static
        base_link -> camera (what a URDF gives)."""
        cls.static = tf2_ros.StaticTransformBroadcaster()
        mount = TransformStamped()
        mount.header.stamp = rospy.Time.now()
        mount.header.frame_id, mount.child_frame_id = "base_link", FRAME_ID
        mount.transform.translation.z = 0.3
        # a forward-looking optical frame: z forward = base x, x right = −base y, y down = −z
        mount.transform.rotation.x, mount.transform.rotation.y = -0.5, 0.5
        mount.transform.rotation.z, mount.transform.rotation.w = -0.5, 0.5
        cls.static.sendTransform(mount)
        broadcaster = tf2_ros.TransformBroadcaster()

        def drive():
            last = None
            while not rospy.is_shutdown():
                now = rospy.Time.now()
                if now == last:          # the bag's clock stands still: nothing new to say
                    time.sleep(0.05)
                    continue
                last = now
                t = TransformStamped()
                t.header.stamp, t.header.frame_id, t.child_frame_id = now, "odom", "base_link"
                t.transform.translation.x = 0.05 * (now.to_sec() % 100.0)
                t.transform.rotation.w = 1.0
                broadcaster.sendTransform(t)
                time.sleep(0.05)

        threading.Thread(target=drive, daemon=True).start()

    @staticmethod
    def timed_call(name, kind, timeout_s):
        """The service's answer, or None if it gives none within timeout_s (wall time)."""
        answer = []

        def call():
            try:
                answer.append(rospy.ServiceProxy(name, kind)())
            except Exception as exc:  # the node went away
                answer.append(exc)

        worker = threading.Thread(target=call, daemon=True)
        worker.start()
        worker.join(timeout_s)
        return answer[0] if answer else None

    @classmethod
    def call_services(cls):
        out = {}
        rospy.wait_for_service("slam/save", timeout=10)
        out["save"] = rospy.ServiceProxy("slam/save", Trigger)()
        folder = str(rospy.get_param("recorder/run_dir", ""))
        out["saved_sizes"] = {name: os.path.getsize(os.path.join(folder, name))
                              for name in os.listdir(folder)} if os.path.isdir(folder) else {}
        rospy.wait_for_service("slam/reset", timeout=10)
        before = cls.status.count()
        rospy.ServiceProxy("slam/reset", Empty)()
        deadline = time.time() + 5   # (a status of a frame already in flight may come first)
        while time.time() < deadline and not any(
                m.state == "INITIALISING" for m in cls.status.all()[before:]):
            time.sleep(0.1)
        out["after_reset"] = cls.status.all()[before:]
        return out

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

    def test_rep105_robot_on_the_bag(self):
        """The compressed run's robot: vision_msgs, map -> odom -> base_link, both services."""
        run = self.runs["compressed"]
        tail = run["output"][-4000:]
        stamps = set(s.to_nsec() for s in run["stamps"])
        self.assertIsNotNone(run["vision"], "vision_msgs not importable in the test")
        self.assertGreaterEqual(len(run["vision"]), FRAMES // 4, tail)
        for msg in run["vision"]:
            self.assertIn(msg.header.stamp.to_nsec(), stamps)
        boxes = [d for m in run["vision"] for d in m.detections]
        self.assertGreater(len(boxes), 0)
        self.assertEqual(boxes[0].results[0].id, 0)   # COCO person
        parents = {}
        for msg in run["tf"]:
            for t in msg.transforms:
                parents.setdefault(t.child_frame_id, set()).add(t.header.frame_id)
        self.assertEqual(parents.get("odom"), {"map"}, parents)
        self.assertEqual(parents.get("base_link"), {"odom"}, parents)   # one parent (REP-105)
        saved = self.services["save"]
        self.assertTrue(saved.success, saved.message)
        sizes = self.services["saved_sizes"]   # the run folder right after slam/save
        for name in ("keyframes_tum.txt", "map_points.ply", "trajectory_tum.txt"):
            self.assertGreater(sizes.get(name, 0), 0, "%s after slam/save: %s (it said %r)"
                               % (name, sizes, saved.message))
        after = self.services["after_reset"]
        self.assertIn("INITIALISING", [m.state for m in after], "slam/status after slam/reset")
        late = self.services.get("late_save")
        self.assertIsNotNone(late, "slam/save gave no answer in 20 s once the bag had ended")
        self.assertTrue(getattr(late, "success", False), late)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_bag_play", BagPlayTest, sys.argv)
