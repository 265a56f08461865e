#!/usr/bin/env python3
"""rostest node (demo_csv.test): runs demo.launch (its own master, a 40-frame clip of the
default video) to its end, and checks that it ends by itself and leaves the files of video mode
in one run folder out_dir/<YYYYmmdd-HHMMSS>/ (out_dir/latest points at it):
recommendations.csv exactly as docs/interfaces.md §4 says, annotated.mp4 with one frame per recorded frame,
and the five reference folders with their four PNGs."""

import csv
import math
import os
import re
import shutil
import tempfile
import unittest

import cv2
import rostest

import ros_test_common as common
from rescue_vslam.io.outputs import reference_indices
from rescue_vslam.planning.sectors import grid_cell, sector_label

FRAMES = 40
HEADER = "frame,rank,sector,cx,cy,confidence,score,path_len_cells,pixel_dist,target_row,target_col"
PNGS = {"sector_map.png", "navigation_map.png", "cost_heatmap.png", "cost_surface.png"}


class DemoCsvTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="rescue_demo_test_")
        cls.out = os.path.join(cls.work, "out")
        port = common.free_port()
        env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
        cls.video = common.default_video()
        cls.output, cls.ended_by_itself, cls.returncode = common.run_to_end(
            ["roslaunch", "-p", str(port), "rescue_vslam", "demo.launch", "video:=" + cls.video,
             "max_frames:=%d" % FRAMES, "out_dir:=" + cls.out], 240, env)
        capture = cv2.VideoCapture(cls.video)
        cls.width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
        cls.height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
        capture.release()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def recorded(self):
        found = re.search(r"recorder_node: (\d+) frame\(s\) recorded of (\d+) images", self.output)
        self.assertIsNotNone(found, "no recorder summary in:\n" + self.output[-3000:])
        return int(found.group(1)), int(found.group(2))

    def test_1_the_launch_ends_with_the_video(self):
        self.assertTrue(self.ended_by_itself, self.output[-3000:])
        self.assertEqual(self.returncode, 0, self.output[-3000:])
        self.assertIn("REQUIRED process [camera_node", self.output)
        recorded, seen = self.recorded()
        self.assertEqual(seen, FRAMES)
        self.assertGreater(recorded, 0)

    def test_2_csv_satisfies_design(self):
        path = os.path.join(self.out, "latest", "recommendations.csv")
        with open(path, newline="") as handle:
            text = handle.read()
        lines = text.splitlines()
        self.assertEqual(lines[0], HEADER)
        self.assertTrue(text.endswith("\n"))
        rows = list(csv.DictReader(lines))
        self.assertGreater(len(rows), 0)
        by_frame = {}
        start = (self.width / 2.0, self.height - 1.0)
        for row in rows:
            self.assertEqual(len(row), 11)
            frame = int(row["frame"])
            self.assertTrue(0 <= frame < FRAMES)
            by_frame.setdefault(frame, []).append(row)
            cx, cy = float(row["cx"]), float(row["cy"])
            self.assertTrue(0 <= cx <= self.width and 0 <= cy <= self.height)
            # cx, cy are written to 0.1 px, the sector and the target cell come of the
            # unrounded centre: next to an edge either side is right
            near = [(cx + dx, cy + dy) for dx in (-0.05, 0.0, 0.05) for dy in (-0.05, 0.0, 0.05)]
            self.assertIn(row["sector"], {sector_label(x, y, self.width, self.height)
                                          for x, y in near})
            cells = {grid_cell(x, y, self.width, self.height, 30, 30) for x, y in near}
            self.assertIn((int(row["target_row"]), int(row["target_col"])), cells)
            self.assertTrue(0.25 <= float(row["confidence"]) <= 1.0)
            self.assertTrue(math.isfinite(float(row["score"])))
            if row["path_len_cells"] != "":
                self.assertGreaterEqual(float(row["path_len_cells"]), 0.0)
            self.assertAlmostEqual(float(row["pixel_dist"]),
                                   math.hypot(cx - start[0], cy - start[1]), delta=0.2)
        frames = [int(r["frame"]) for r in rows]
        self.assertEqual(frames, sorted(frames))   # written frame by frame, in order
        for frame, items in by_frame.items():
            self.assertEqual([int(r["rank"]) for r in items], list(range(1, len(items) + 1)))
            self.assertLessEqual(len(items), 5)
            scores = [float(r["score"]) for r in items]
            self.assertEqual(scores, sorted(scores, reverse=True))
        recorded, _ = self.recorded()
        self.assertLessEqual(len(by_frame), recorded)
        self.assertGreater(len(by_frame), recorded // 2)   # the video has people in most frames

    def test_3_video_and_reference_frames(self):
        recorded, _ = self.recorded()
        # one run folder <YYYYmmdd-HHMMSS>, named by the recorder's summary; latest points at it
        self.assertEqual(sorted(os.listdir(self.out)), sorted(["latest", os.readlink(
            os.path.join(self.out, "latest"))]))
        self.assertRegex(os.readlink(os.path.join(self.out, "latest")), r"^\d{8}-\d{6}(-\d+)?$")
        self.assertIn(os.path.realpath(os.path.join(self.out, "latest")), self.output)
        self.assertFalse(os.path.exists(os.path.join(self.out, "latest", "annotated.mkv")))
        capture = cv2.VideoCapture(os.path.join(self.out, "latest", "annotated.mp4"))
        self.assertTrue(capture.isOpened())
        count = 0
        while True:
            ok, frame = capture.read()
            if not ok:
                break
            if count == 0:
                self.assertEqual(frame.shape[:2], (self.height, 2 * self.width))
            count += 1
        capture.release()
        self.assertEqual(count, recorded)
        folders = sorted(os.listdir(os.path.join(self.out, "latest", "reference")))
        planned = reference_indices(FRAMES)
        self.assertEqual(len(folders), len(planned), folders)
        for name, want in zip(folders, planned):
            self.assertRegex(name, r"^frame_\d{6}$")
            self.assertGreaterEqual(int(name[6:]), want)   # that frame, or the next recorded
            self.assertEqual(set(os.listdir(os.path.join(self.out, "latest", "reference", name))), PNGS)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_demo_csv", DemoCsvTest)
