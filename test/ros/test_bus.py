#!/usr/bin/env python3
"""rostest node (bus.test): feeds Ultralytics' bus.jpg (four people) as camera/image_raw to
detector_node and planner_node, and checks what comes back: the DetectionArray (persons,
sectors, centroids, header), the ranked recommendations, the A* path, the grids, the markers,
that a new mask on planner/mask makes the planner re-plan, that an RGBA mask follows the mask
rule (alpha is transparency), and that a mask of another size is planned all blocked (the
planner fails closed; resize_mask is false here)."""

import math
import os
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
from nav_msgs.msg import OccupancyGrid, Path
from sensor_msgs.msg import Image
from visualization_msgs.msg import Marker, MarkerArray

import ros_test_common as common
from rescue_vslam.params.loader import load_config
from rescue_vslam.msg import DetectionArray, RecommendationArray
from rescue_vslam.planning.sectors import grid_cell, sector_label

FRAME_ID = "bus_camera"
# Centroids of the four people in bus.jpg (810x1080) as YOLO11n finds them; other exports of
# the same model land within a few pixels.
EXPECTED = [(145, 650, "B1"), (284, 632, "B2"), (740, 636, "B3"), (32, 716, "B1")]
TOLERANCE_PX = 30.0


def cell_of(point, info):
    """Navigation cell (row, col) of a point of the planner's grid plane."""
    col = (point.x - info.origin.position.x) / info.resolution - 0.5
    row = (point.y - info.origin.position.y) / info.resolution - 0.5
    return int(round(row)), int(round(col))


class BusTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_bus")
        cls.config = load_config()
        cls.frame = cv2.imread(common.bus_image_path())
        assert cls.frame is not None, "bus.jpg not readable"
        cls.height, cls.width = cls.frame.shape[:2]
        cls.detections = common.Collector("detections", DetectionArray)
        cls.recommendations = common.Collector("planner/recommendations", RecommendationArray)
        cls.paths = common.Collector("planner/path", Path)
        cls.occupancy = common.Collector("planner/occupancy", OccupancyGrid)
        cls.cost = common.Collector("planner/cost_field", OccupancyGrid)
        cls.markers = common.Collector("planner/markers", MarkerArray)
        cls.overlay = common.Collector("detections/image", Image, queue_size=2, buff_size=2 ** 24)
        cls.nav_overlay = common.Collector("planner/image", Image, queue_size=2, buff_size=2 ** 24)
        cls.image_pub = rospy.Publisher("camera/image_raw", Image, queue_size=2)
        cls.mask_pub = rospy.Publisher("planner/mask", Image, queue_size=1, latch=True)
        # the detector subscribes to the images once its model is loaded; the planner is
        # ready once it publishes (it subscribes to detections right after advertising)
        got = common.wait_connections(cls.image_pub, 1, 60)
        assert got >= 1, "detector_node did not subscribe to camera/image_raw"
        collectors = [cls.detections, cls.recommendations, cls.paths, cls.occupancy, cls.cost,
                      cls.markers, cls.overlay, cls.nav_overlay]
        assert common.wait_subscribed(collectors, 30), "detector_node / planner_node not up"
        time.sleep(0.5)
        cls.sent = []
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
            time.sleep(0.5)

    @classmethod
    def tearDownClass(cls):
        cls.running = False

    def first_full_frame(self):
        """The first DetectionArray answering one of our images (the detector may skip some)."""
        msg = self.detections.wait_for(lambda m: m.header.stamp in self.sent, 60)
        self.assertIsNotNone(msg, "no detections for the bus image")
        return msg

    def test_1_detections(self):
        msg = self.first_full_frame()
        self.assertEqual(msg.header.frame_id, FRAME_ID)
        self.assertIn(msg.header.stamp, self.sent)
        self.assertEqual((msg.image_width, msg.image_height), (self.width, self.height))
        self.assertEqual(len(msg.detections), 4, [(d.label, d.confidence) for d in msg.detections])
        for det in msg.detections:
            self.assertEqual(det.label, "person")
            self.assertEqual(det.class_id, 0)
            self.assertGreaterEqual(det.confidence, self.config.min_conf)
            self.assertAlmostEqual(det.cx, (det.x1 + det.x2) / 2.0, places=2)
            self.assertAlmostEqual(det.cy, (det.y1 + det.y2) / 2.0, places=2)
            self.assertEqual(det.sector, sector_label(det.cx, det.cy, self.width, self.height))
            self.assertEqual((det.nav_row, det.nav_col),
                             grid_cell(det.cx, det.cy, self.width, self.height, 30, 30))
        unmatched = list(msg.detections)
        for x, y, sector in EXPECTED:
            best = min(unmatched, key=lambda d: math.hypot(d.cx - x, d.cy - y))
            self.assertLess(math.hypot(best.cx - x, best.cy - y), TOLERANCE_PX,
                            "no person near (%d, %d)" % (x, y))
            self.assertEqual(best.sector, sector)
            unmatched.remove(best)
        confidences = [d.confidence for d in msg.detections]
        self.assertEqual(confidences, sorted(confidences, reverse=True))

    def test_2_recommendations_and_path(self):
        det = self.first_full_frame()
        rec = self.recommendations.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
        self.assertIsNotNone(rec, "no recommendations with the image's stamp")
        self.assertEqual(rec.header.frame_id, FRAME_ID)
        recs = rec.recommendations
        self.assertEqual([r.rank for r in recs], [1, 2, 3, 4])
        self.assertEqual(sorted(r.detection_index for r in recs), [0, 1, 2, 3])
        scores = [r.score for r in recs]
        self.assertEqual(scores, sorted(scores, reverse=True))
        for r in recs:
            d = det.detections[r.detection_index]
            self.assertEqual(r.sector, d.sector)
            self.assertEqual((r.target_row, r.target_col), (d.nav_row, d.nav_col))
            self.assertTrue(r.reachable)          # no mask: every cell is free
            self.assertGreater(r.path_length, 0)
            start = (self.width / 2.0, self.height - 1.0)
            self.assertAlmostEqual(r.pixel_distance, math.hypot(d.cx - start[0], d.cy - start[1]),
                                   places=1)
        # the recommended person is the most confident one on the left (B1)
        best = det.detections[recs[0].detection_index]
        self.assertEqual(best.sector, "B1")
        self.assertLess(math.hypot(best.cx - 145, best.cy - 650), TOLERANCE_PX)

        occ = self.occupancy.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
        self.assertIsNotNone(occ)
        self.assertEqual((occ.info.height, occ.info.width), (30, 30))
        self.assertEqual(set(occ.data), {0})
        cost = self.cost.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
        self.assertIsNotNone(cost)
        values = np.array(cost.data).reshape(30, 30)
        start_cell = grid_cell(self.width / 2.0, self.height - 1.0, self.width, self.height, 30, 30)
        self.assertEqual(values[start_cell], 0)
        self.assertEqual(values.max(), 99)
        self.assertGreaterEqual(values.min(), 0)     # all reachable without a mask

        path = self.paths.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
        self.assertIsNotNone(path, "no planner/path with the image's stamp")
        cells = [cell_of(p.pose.position, occ.info) for p in path.poses]
        self.assertEqual(cells[0], start_cell)
        self.assertEqual(cells[-1], (best.nav_row, best.nav_col))
        for a, b in zip(cells, cells[1:]):
            self.assertLessEqual(max(abs(a[0] - b[0]), abs(a[1] - b[1])), 1)
        length = sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(cells, cells[1:]))
        self.assertAlmostEqual(length, recs[0].path_length, places=3)
        # each recommendation carries its A* path: rank 1's is planner/path
        self.assertEqual(list(zip(recs[0].path_rows, recs[0].path_cols)), cells)
        for r in recs:
            self.assertEqual(len(r.path_rows), len(r.path_cols))
            self.assertEqual((r.path_rows[0], r.path_cols[0]), start_cell)
            self.assertEqual((r.path_rows[-1], r.path_cols[-1]), (r.target_row, r.target_col))

        markers = self.markers.wait_for(
            lambda m: any(k.header.stamp == det.header.stamp for k in m.markers), 30)
        self.assertIsNotNone(markers)
        texts = [k for k in markers.markers if k.action == Marker.ADD]
        self.assertEqual(len(texts), 4)
        for r in recs:
            marker = [k for k in texts if k.id == r.detection_index][0]
            self.assertTrue(marker.text.startswith("#%d %s" % (r.rank, r.sector)), marker.text)

    def test_3_overlay_images(self):
        for collector, topic in ((self.overlay, "detections/image"),
                                 (self.nav_overlay, "planner/image")):
            msg = collector.wait_for(lambda m: m.header.stamp in self.sent, 30)
            self.assertIsNotNone(msg, "no %s" % topic)
            self.assertEqual((msg.width, msg.height, msg.encoding),
                             (self.width, self.height, "bgr8"))
            drawn = np.frombuffer(msg.data, np.uint8).reshape(self.height, self.width, 3)
            self.assertGreater(np.abs(drawn.astype(int) - self.frame.astype(int)).mean(), 1.0)

    def test_4_replans_when_the_mask_changes(self):
        det = self.first_full_frame()
        before = self.paths.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
        self.assertIsNotNone(before)
        # stop the images: from now on only the mask can make the planner plan again
        type(self).running = False
        self.thread.join(2)
        time.sleep(1.5)
        last_stamp = self.detections.last().header.stamp
        n_occ = self.occupancy.count()
        mask = self.wall_mask()
        stamp = rospy.Time.now()
        self.mask_pub.publish(common.image_msg(mask, stamp, FRAME_ID, "mono8"))
        occ = None
        deadline = time.time() + 20
        while time.time() < deadline and occ is None:
            for m in self.occupancy.all()[n_occ:]:
                if 100 in m.data:
                    occ = m
            time.sleep(0.1)
        self.assertIsNotNone(occ, "the planner did not re-plan after the new mask")
        self.assertEqual(occ.header.stamp, last_stamp)   # re-planned the last detections
        grid = np.array(occ.data).reshape(30, 30)
        self.assertTrue((grid[21:24, :27] == 100).all())
        self.assertTrue((grid[21:24, 27:] == 0).all())
        self.assertTrue((grid[:21] == 0).all() and (grid[24:] == 0).all())
        path = self.paths.wait_for(lambda m: m.header.stamp == last_stamp and m is not before
                                   and len(m.poses) != len(before.poses), 10)
        self.assertIsNotNone(path, "no new path after the mask changed")
        cells = [cell_of(p.pose.position, occ.info) for p in path.poses]
        self.assertTrue(all(grid[c] == 0 for c in cells), "the path crosses the wall")
        self.assertTrue(any(c[1] >= 27 for c in cells if 21 <= c[0] <= 23))
        self.assertGreater(len(path.poses), len(before.poses))
        cost = self.cost.wait_for(lambda m: m.header.stamp == last_stamp and
                                  np.array(m.data).reshape(30, 30)[22, 0] == -1, 10)
        self.assertIsNotNone(cost, "the cost field does not mark the wall unreachable")

    def wall_mask(self):
        """A wall over nav rows 21-23, open only in the rightmost 3 columns."""
        mask = np.zeros((self.height, self.width), np.uint8)
        top, bottom = int(21 * self.height / 30.0) + 1, int(24 * self.height / 30.0) - 1
        mask[top:bottom, :int(27 * self.width / 30.0) - 1] = 255
        return mask

    def replan_with(self, mask_msg):
        """Publish a mask (images stopped since test_4) and return the occupancy grid (30x30)
        of the re-plan of the last detections, and the recommendations of that re-plan."""
        last_stamp = self.detections.last().header.stamp
        n_occ, n_rec = self.occupancy.count(), self.recommendations.count()
        self.mask_pub.publish(mask_msg)
        deadline = time.time() + 20
        while time.time() < deadline:
            occs = [m for m in self.occupancy.all()[n_occ:] if m.header.stamp == last_stamp]
            recs = [m for m in self.recommendations.all()[n_rec:]
                    if m.header.stamp == last_stamp]
            if occs and recs:
                return np.array(occs[-1].data).reshape(30, 30), recs[-1]
            time.sleep(0.1)
        self.fail("the planner did not re-plan after the mask %s" % mask_msg.encoding)

    def test_6_rgba_mask_alpha_is_transparency(self):
        type(self).running = False                       # (when run alone)
        self.thread.join(2)
        rgba = np.zeros((self.height, self.width, 4), np.uint8)
        rgba[:, :, 3] = 255                              # opaque black: free
        rgba[self.wall_mask() != 0] = (255, 0, 0, 255)  # opaque red: the wall
        rgba[: self.height // 3, :, :3] = (255, 0, 0)    # red, but erased (alpha 0): free
        rgba[: self.height // 3, :, 3] = 0
        msg = common.image_msg(rgba, rospy.Time.now(), FRAME_ID, "rgba8")
        grid, rec = self.replan_with(msg)
        self.assertEqual(int((grid == 100).sum()), 3 * 27, "RGBA mask not read as the wall")
        self.assertTrue((grid[21:24, :27] == 100).all())
        self.assertTrue(all(r.reachable for r in rec.recommendations))  # through the gap

    def test_7_mask_of_another_size_is_all_blocked(self):
        type(self).running = False
        self.thread.join(2)
        small = np.zeros((self.height // 2, self.width // 2), np.uint8)   # all free, but
        msg = common.image_msg(small, rospy.Time.now(), FRAME_ID, "mono8")  # the wrong size
        grid, rec = self.replan_with(msg)
        self.assertTrue((grid == 100).all(), "a mask of another size was not planned blocked")
        self.assertTrue(rec.recommendations)
        self.assertFalse(any(r.reachable for r in rec.recommendations))
        # a mask of the right size again: planned by it
        grid, rec = self.replan_with(common.image_msg(
            np.zeros((self.height, self.width), np.uint8), rospy.Time.now(), FRAME_ID, "mono8"))
        self.assertFalse(grid.any())
        self.assertTrue(all(r.reachable for r in rec.recommendations))

    def test_5_mask_file_param(self):
        """A second planner (namespace /masked) with ~mask = a PNG file gets the detections
        we relay to it and plans around the wall in the file."""
        det = self.first_full_frame()
        folder = tempfile.mkdtemp(prefix="rescue_mask_")
        path = os.path.join(folder, "wall.png")
        cv2.imwrite(path, self.wall_mask())
        occupancy = common.Collector("/masked/planner/occupancy", OccupancyGrid)
        recs = common.Collector("/masked/planner/recommendations", RecommendationArray)
        relay = rospy.Publisher("/masked/detections", DetectionArray, queue_size=5, latch=True)
        scripts = os.path.join(common.PACKAGE_ROOT, "scripts")
        proc = subprocess.Popen([sys.executable, os.path.join(scripts, "planner_node"),
                                 "__ns:=/masked", "__name:=masked_planner", "_mask:=" + path])
        try:
            common.wait_connections(relay, 1, 30)
            deadline = time.time() + 30   # our subscribers connected to the new planner too
            while time.time() < deadline and (occupancy.sub.get_num_connections() < 1
                                              or recs.sub.get_num_connections() < 1):
                time.sleep(0.1)
            time.sleep(0.5)
            relay.publish(det)
            occ = occupancy.wait_for(lambda m: m.header.stamp == det.header.stamp, 30)
            self.assertIsNotNone(occ, "no /masked/planner/occupancy")
            grid = np.array(occ.data).reshape(30, 30)
            self.assertTrue((grid[21:24, :27] == 100).all())
            self.assertEqual(int((grid == 100).sum()), 3 * 27)
            rec = recs.wait_for(lambda m: m.header.stamp == det.header.stamp, 10)
            self.assertIsNotNone(rec)
            self.assertTrue(all(r.reachable for r in rec.recommendations))  # through the gap
            direct = self.recommendations.wait_for(
                lambda m: m.header.stamp == det.header.stamp, 5)
            longer = dict((r.detection_index, r.path_length) for r in rec.recommendations)
            for r in direct.recommendations:
                self.assertGreater(longer[r.detection_index], r.path_length)
        finally:
            proc.terminate()
            proc.wait(10)
            os.unlink(path)
            os.rmdir(folder)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_bus", BusTest)
