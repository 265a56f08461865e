#!/usr/bin/env python3
"""rostest node (vision.test): detections/vision (vision_msgs/Detection2DArray) out of
detector_node, checked against its own DetectionArray of the same image; and planner_node with
~input: vision, fed only by this test's Detection2DArray (persons, a car, a person below
min_conf) and CameraInfo, answering with recommendations of the persons kept."""

import threading
import time
import unittest

import cv2
import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image
from vision_msgs.msg import Detection2D, Detection2DArray, ObjectHypothesisWithPose

import ros_test_common as common
from rescue_vslam.detection.detector import make_detection
from rescue_vslam.msg import DetectionArray, RecommendationArray
from rescue_vslam.params.loader import load_config
from rescue_vslam.planning.plan import plan_frame
from rescue_vslam.planning.sectors import grid_cell

FRAME_ID = "bus_camera"
W, H = 640, 480
# (cx, cy, size_x, size_y, [(class id, score)]) of the test's own detector
BOXES = [(120, 300, 60, 160, [(0, 0.9)]),
         (500, 260, 50, 140, [(2, 0.95), (0, 0.55)]),   # car or person: the person, 0.55
         (320, 420, 80, 100, [(2, 0.99)]),              # a car only: not planned
         (400, 200, 40, 90, [(0, 0.05)])]               # below min_conf: not planned


class VisionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_vision")
        cls.config = load_config()
        frame = cv2.imread(common.bus_image_path())
        assert frame is not None, "bus.jpg not readable"
        cls.frame = frame
        cls.detections = common.Collector("det/detections", DetectionArray)
        cls.vision = common.Collector("det/detections/vision", Detection2DArray)
        cls.recommendations = common.Collector("plan/planner/recommendations",
                                               RecommendationArray)
        cls.image_pub = rospy.Publisher("det/camera/image_raw", Image, queue_size=2)
        cls.info_pub = rospy.Publisher("plan/camera/camera_info", CameraInfo, queue_size=2)
        cls.vision_pub = rospy.Publisher("plan/detections/vision", Detection2DArray,
                                         queue_size=2)
        assert common.wait_connections(cls.image_pub, 1, 60) >= 1, \
            "detector_node did not subscribe to det/camera/image_raw"
        assert common.wait_connections(cls.vision_pub, 1, 30) >= 1, \
            "planner_node did not subscribe to plan/detections/vision"
        assert common.wait_connections(cls.info_pub, 1, 30) >= 1
        assert common.wait_subscribed([cls.detections, cls.vision, cls.recommendations], 30)
        time.sleep(0.5)
        cls.sent, cls.sent_vision = [], []
        cls.running = True
        cls.thread = threading.Thread(target=cls.feed)
        cls.thread.daemon = True
        cls.thread.start()

    @classmethod
    def feed(cls):
        while cls.running and not rospy.is_shutdown():
            stamp = rospy.Time.now()
            cls.sent.append(stamp)
            cls.image_pub.publish(common.image_msg(cls.frame, stamp, FRAME_ID))
            info = CameraInfo(width=W, height=H)
            info.header.stamp, info.header.frame_id = stamp, "other_camera"
            cls.info_pub.publish(info)
            cls.sent_vision.append(stamp)
            cls.vision_pub.publish(cls.other_detector(stamp))
            time.sleep(0.5)

    @staticmethod
    def other_detector(stamp):
        msg = Detection2DArray()
        msg.header.stamp, msg.header.frame_id = stamp, "other_camera"
        for cx, cy, sx, sy, hyps in BOXES:
            det = Detection2D(header=msg.header)
            det.bbox.center.x, det.bbox.center.y = cx, cy
            det.bbox.size_x, det.bbox.size_y = sx, sy
            det.results = [ObjectHypothesisWithPose(id=c, score=s) for c, s in hyps]
            msg.detections.append(det)
        return msg

    @classmethod
    def tearDownClass(cls):
        cls.running = False

    def test_1_detections_vision_is_detections(self):
        vis = self.vision.wait_for(lambda m: m.header.stamp in self.sent, 60)
        self.assertIsNotNone(vis, "no detections/vision with one of our images' stamps")
        self.assertEqual(vis.header.frame_id, FRAME_ID)
        ours = self.detections.wait_for(lambda m: m.header.stamp == vis.header.stamp, 10)
        self.assertIsNotNone(ours, "no detections of the same image")
        self.assertEqual(len(vis.detections), len(ours.detections))
        self.assertEqual(len(vis.detections), 4)     # bus.jpg's four people (bus.test)
        for sent, det in zip(vis.detections, ours.detections):
            self.assertEqual(sent.header.stamp, vis.header.stamp)
            self.assertEqual(len(sent.results), 1)
            self.assertEqual(sent.results[0].id, det.class_id)
            self.assertEqual(sent.results[0].id, 0)
            self.assertAlmostEqual(sent.results[0].score, det.confidence, places=6)
            self.assertAlmostEqual(sent.bbox.center.x, det.cx, places=3)
            self.assertAlmostEqual(sent.bbox.center.y, det.cy, places=3)
            self.assertAlmostEqual(sent.bbox.size_x, det.x2 - det.x1, places=3)
            self.assertAlmostEqual(sent.bbox.size_y, det.y2 - det.y1, places=3)

    def test_2_planner_fed_by_vision_msgs(self):
        rec = self.recommendations.wait_for(lambda m: m.header.stamp in self.sent_vision, 30)
        self.assertIsNotNone(rec, "planner_node (~input: vision) recommended nothing")
        self.assertEqual(rec.header.frame_id, "other_camera")
        kept = [make_detection(0, "person", 0.9, 90, 220, 150, 380),
                make_detection(0, "person", 0.55, 475, 190, 525, 330)]
        want = plan_frame(kept, W, H, self.config)
        got = [(r.rank, r.detection_index, (r.target_row, r.target_col), r.sector)
               for r in rec.recommendations]
        self.assertEqual(got, [(p.rank, p.index, p.cell, p.sector) for p in want.ranked])
        self.assertEqual(rec.recommendations[0].target_row, grid_cell(
            120, 300, W, H, self.config.nav_rows, self.config.nav_cols)[0])
        for r, p in zip(rec.recommendations, want.ranked):
            self.assertAlmostEqual(r.score, p.score, places=5)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "vision_msgs_in_and_out", VisionTest)
