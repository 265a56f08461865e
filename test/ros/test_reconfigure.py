#!/usr/bin/env python3
"""rostest node (reconfigure.test): planner_node's weights and start pixel through
dynamic_reconfigure.client; the recommendations of the same detections follow §3's score.
detector_node's min_conf (in namespace det): the bus image's people above it."""

import math
import unittest

import cv2
import rospy
import rostest
from dynamic_reconfigure.client import Client
from sensor_msgs.msg import Image
from std_msgs.msg import Header

import ros_test_common as common
from rescue_vslam.msg import Detection, DetectionArray, RecommendationArray

W, H = 640, 480
# (confidence, cx, cy): a confident person far from the start, a less sure one near it
PEOPLE = [(0.9, 100.0, 60.0), (0.5, 330.0, 420.0)]


def detections(stamp):
    msg = DetectionArray(header=Header(stamp=stamp, frame_id="camera_optical"),
                         image_width=W, image_height=H)
    for conf, cx, cy in PEOPLE:
        msg.detections.append(Detection(label="person", class_id=0, confidence=conf,
                                        x1=cx - 20, y1=cy - 50, x2=cx + 20, y2=cy + 50,
                                        cx=cx, cy=cy))
    return msg


class ReconfigureTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_reconfigure")
        cls.recs = common.Collector("planner/recommendations", RecommendationArray)
        cls.pub = rospy.Publisher("detections", DetectionArray, queue_size=5, latch=True)
        cls.client = Client("planner_node", timeout=30)

    def plan(self, **changes):
        """Reconfigure (when asked), then the plan of PEOPLE: {index: Recommendation}."""
        answer = None
        if changes:
            answer = self.client.update_configuration(changes)
        stamp = rospy.Time.now()
        self.pub.publish(detections(stamp))
        msg = self.recs.wait_for(lambda m: m.header.stamp == stamp, 20)
        self.assertIsNotNone(msg, "no recommendations")
        return {r.detection_index: r for r in msg.recommendations}, answer

    def expected(self, w_conf, w_path, w_dist, start, recs):
        confs = [p[0] for p in PEOPLE]
        dists = [math.hypot(p[1] - start[0], p[2] - start[1]) for p in PEOPLE]
        lengths = [recs[i].path_length for i in range(len(PEOPLE))]
        out = []
        for i in range(len(PEOPLE)):
            out.append(w_conf * confs[i] / max(confs) + w_path * (1 - lengths[i] / max(lengths))
                       + w_dist * (1 - dists[i] / max(dists)))
        return out

    def check(self, recs, w_conf, w_path, w_dist, start):
        want = self.expected(w_conf, w_path, w_dist, start, recs)
        for i, score in enumerate(want):
            self.assertAlmostEqual(recs[i].score, score, places=4, msg=(i, w_conf, w_path,
                                                                        w_dist, start))
            self.assertAlmostEqual(recs[i].pixel_distance,
                                   math.hypot(PEOPLE[i][1] - start[0], PEOPLE[i][2] - start[1]),
                                   places=3)

    def test_1_weights_and_start(self):
        config = self.client.get_configuration(timeout=10)
        self.assertAlmostEqual(config["w_path"], 0.5)      # the node's value, not the .cfg's
        self.assertEqual((config["start_x"], config["start_y"]), (-1, -1))
        recs, _ = self.plan()
        bottom = (W / 2.0, H - 1.0)
        self.check(recs, 0.6, 0.5, 0.1, bottom)
        recs, _ = self.plan(w_conf=1.0, w_path=0.0, w_dist=0.0)
        self.check(recs, 1.0, 0.0, 0.0, bottom)
        self.assertEqual(recs[0].rank, 1)                   # confidence alone: the sure one
        recs, _ = self.plan(w_conf=0.0, w_dist=1.0)
        self.check(recs, 0.0, 0.0, 1.0, bottom)
        self.assertEqual(recs[1].rank, 1)                   # distance alone: the near one
        recs, _ = self.plan(start_x=100, start_y=100)
        self.check(recs, 0.0, 0.0, 1.0, (100.0, 100.0))
        self.assertEqual(recs[0].rank, 1)                   # now the far one is near
        recs, _ = self.plan(start_x=-1)
        self.check(recs, 0.0, 0.0, 1.0, bottom)

    def test_2_out_of_range_clamped(self):
        answer = self.client.update_configuration({"w_conf": -3.0, "w_dist": 1e9})
        self.assertEqual(answer["w_conf"], 0.0)
        self.assertEqual(answer["w_dist"], 10.0)
        self.assertEqual(rospy.get_param("planner_node/w_conf"), 0.0)
        recs, _ = self.plan()
        self.check(recs, 0.0, answer["w_path"], 10.0, (
            (W / 2.0, H - 1.0) if answer["start_x"] < 0 else (answer["start_x"],
                                                              answer["start_y"])))


    def test_3_detector_min_conf(self):
        client = Client("det/detector_node", timeout=60)
        found = common.Collector("det/detections", DetectionArray)
        pub = rospy.Publisher("det/camera/image_raw", Image, queue_size=1)
        frame = cv2.imread(common.bus_image_path())
        self.assertTrue(common.wait_connections(pub, 1, 90), "detector_node not subscribed")

        def confidences():
            stamp = rospy.Time.now()
            pub.publish(common.image_msg(frame, stamp, "camera_optical"))
            msg = found.wait_for(lambda m: m.header.stamp == stamp, 30)
            self.assertIsNotNone(msg, "no detections")
            return sorted(d.confidence for d in msg.detections)

        self.assertAlmostEqual(client.get_configuration(timeout=10)["min_conf"], 0.25)
        low = confidences()
        self.assertGreaterEqual(len(low), 3)          # the bus image's people
        self.assertTrue(all(c >= 0.25 for c in low))
        cut = (low[0] + low[-1]) / 2.0
        client.update_configuration({"min_conf": cut})
        high = confidences()
        self.assertTrue(0 < len(high) < len(low), (low, cut, high))
        self.assertTrue(all(c >= cut for c in high))
        answer = client.update_configuration({"min_conf": 7.0})
        self.assertEqual(answer["min_conf"], 1.0)   # clamped to the .cfg's range


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "planner_reconfigure", ReconfigureTest)
