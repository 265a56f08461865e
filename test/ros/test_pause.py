#!/usr/bin/env python3
"""rostest node (pause.test): plays the default video as the camera, stops for 5 s, resumes;
every node (SLAM, detector, planner, recorder) must still be alive and answer the frames sent
after the pause."""

import time
import unittest

import cv2
import rosnode
import rospy
import rostest
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header, UInt32

import ros_test_common as common
from rescue_vslam.msg import DetectionArray, RecommendationArray, SlamStatus

NODES = ["/slam_node", "/detector_node", "/planner_node", "/recorder_node"]
RATE_HZ = 5.0
PAUSE_S = 5.0


class PauseTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_pause")
        capture = cv2.VideoCapture(common.default_video())
        cls.frames = []
        while len(cls.frames) < 40:
            ok, frame = capture.read()
            if not ok:
                break
            cls.frames.append(frame)
        capture.release()
        assert len(cls.frames) == 40, "default video unreadable"
        cls.detections = common.Collector("detections", DetectionArray)
        cls.recommendations = common.Collector("planner/recommendations", RecommendationArray)
        cls.status = common.Collector("slam/status", SlamStatus)
        cls.recorded = common.Collector("recorder/frames", UInt32)
        cls.image_pub = rospy.Publisher("camera/image_raw", Image, queue_size=2)
        cls.info_pub = rospy.Publisher("camera/camera_info", CameraInfo, queue_size=2)
        # SLAM, detector and recorder take the images (the planner only for planner/image)
        got = common.wait_connections(cls.image_pub, 3, 60)
        assert got >= 3, "the nodes did not subscribe to camera/image_raw (%d)" % got
        assert common.wait_subscribed([cls.detections, cls.recommendations, cls.status,
                                       cls.recorded], 30), "a node does not publish"
        h, w = cls.frames[0].shape[:2]
        cls.info = CameraInfo(width=w, height=h, K=[665.0, 0, w / 2.0, 0, 665.0, h / 2.0, 0, 0, 1],
                              D=[0.0] * 5, R=[1, 0, 0, 0, 1, 0, 0, 0, 1],
                              P=[665.0, 0, w / 2.0, 0, 0, 665.0, h / 2.0, 0, 0, 0, 1, 0],
                              distortion_model="plumb_bob")
        cls.before = cls.play(cls.frames[:15])
        cls.pause_end = None
        time.sleep(PAUSE_S)
        cls.recorded_at_pause = cls.recorded.last().data if cls.recorded.last() else 0
        cls.alive_in_pause = dict((n, rosnode.rosnode_ping(n, max_count=1)) for n in NODES)
        cls.after = cls.play(cls.frames[15:])
        time.sleep(3.0)   # let the last frames through

    @classmethod
    def play(cls, frames):
        stamps = []
        for frame in frames:
            header = Header(stamp=rospy.Time.now(), frame_id="camera_optical")
            stamps.append(header.stamp)
            cls.info.header = header
            cls.image_pub.publish(common.image_msg(frame, header.stamp, header.frame_id, "bgr8"))
            cls.info_pub.publish(cls.info)
            time.sleep(1.0 / RATE_HZ)
        return set(stamps)

    def answered_after(self, collector):
        return [m for m in collector.all() if m.header.stamp in self.after]

    def test_nodes_alive_during_and_after_the_pause(self):
        for node, alive in self.alive_in_pause.items():
            self.assertTrue(alive, "%s died during the pause" % node)
        for node in NODES:
            self.assertTrue(rosnode.rosnode_ping(node, max_count=1), "%s died" % node)

    def test_frames_before_the_pause_were_processed(self):
        self.assertTrue([m for m in self.detections.all() if m.header.stamp in self.before])
        self.assertTrue([m for m in self.status.all() if m.header.stamp in self.before])
        self.assertGreater(self.recorded_at_pause, 0)

    def test_every_node_answers_after_the_pause(self):
        self.assertTrue(self.answered_after(self.detections), "detector silent after the pause")
        self.assertTrue(self.answered_after(self.recommendations), "planner silent after the pause")
        self.assertTrue(self.answered_after(self.status), "SLAM silent after the pause")
        self.assertGreater(self.recorded.last().data, self.recorded_at_pause,
                           "recorder wrote nothing after the pause")


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_pause", PauseTest)
