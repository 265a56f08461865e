#!/usr/bin/env python3
"""rostest node (survivors.test): a clip of the rescue scenario (seed 1, frames 60-139, two
people: one standing, one walking) through camera_node, slam_node (camera_height_m set),
detector_node, survivor_node and recorder_node (survivors_pipeline.launch, started here on the
test's master). Checks that ``survivors`` and ``survivors/markers`` come in frame ``map``,
that the markers are one cylinder and one label per survivor, that each survivor keeps its id
(never dropped, the same first sighting) and stays with one real person of the ground truth
(the map aligned to the scenario's camera poses by Sim(3)), and that the recorder leaves
survivors.csv and trajectory_tum.txt in the trajectory's axes.

The scenario is generated once into .cache/data/ (about 30 s) and reused."""

import collections
import csv
import json
import os
import shutil
import sys
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import Path
from sensor_msgs.msg import CameraInfo
from visualization_msgs.msg import Marker, MarkerArray

import ros_test_common as common
from rescue_vslam.msg import SurvivorArray
from rescue_vslam_ros import frames

SEED, FRAMES, FIRST = 1, 140, 60
RATE = 4.0
LAUNCH = os.path.join(common.HERE, "survivors_pipeline.launch")
MATCH_M = 1.5       # a survivor this near a person of the ground truth is that person
HEADER = "id,x,y,z,first_frame,last_frame,frames_seen,best_confidence,moving"


class SurvivorsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        from rescue_vslam.scenario.generator import load
        rospy.init_node("test_survivors")
        cls.scenario = load(common.scenario_dir(SEED, FRAMES, "RESCUE_SURVIVORS_SCENARIO"))
        info = json.load(open(os.path.join(cls.scenario.path, "scenario.json")))
        cls.work = tempfile.mkdtemp(prefix="rescue_survivors_test_")
        clip = os.path.join(cls.work, "images")
        os.mkdir(clip)
        for k in range(FIRST, FRAMES):
            os.symlink(cls.scenario.frames[k], os.path.join(clip, "%06d.png" % k))
        cls.out = os.path.join(cls.work, "out")
        cls.survivors = common.Collector("survivors", SurvivorArray, queue_size=50)
        cls.markers = common.Collector("survivors/markers", MarkerArray, queue_size=50)
        cls.paths = common.Collector("slam/path", Path, queue_size=10, buff_size=2 ** 24)
        cls.infos = common.Collector("camera/camera_info", CameraInfo, queue_size=50)
        cls.output, _, _ = common.run_to_end(
            ["roslaunch", LAUNCH, "images:=" + clip,
             "camera_info:=" + os.path.join(cls.scenario.path, "camera_info.yaml"),
             "camera_height:=%.6f" % info["camera_height_m"], "out_dir:=" + cls.out,
             "rate:=%g" % RATE], 150)
        time.sleep(0.5)
        # the clip's frame of each image stamp (camera_node sends an info per image)
        cls.frame_of = {m.header.stamp.to_nsec(): FIRST + k
                        for k, m in enumerate(cls.infos.all())}
        cls.people = collections.defaultdict(dict)   # frame -> person id -> (x, y, z)
        for row in cls.scenario.people:
            cls.people[row.frame][row.person_id] = np.array([row.x, row.y, row.z])
        cls.visible = {row.person_id for row in cls.scenario.people
                       if FIRST <= row.frame < FRAMES and row.visible > 0.3}

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.work, ignore_errors=True)

    def tail(self):
        return self.output[-4000:]

    def lines(self, word):
        return "\n".join(line for line in self.output.splitlines() if word in line)

    # -- helpers ----------------------------------------------------------------------------

    def alignment(self, path):
        """The Sim(3) from map to the scenario's world fitted on the path's cameras, or None
        when the path is too short."""
        from rescue_vslam.slam.evaluation import ate
        est, ref = [], []
        for pose in path.poses:
            f = self.frame_of.get(pose.header.stamp.to_nsec())
            if f is None:
                continue
            p = pose.pose.position
            est.append([p.x, p.y, p.z])
            ref.append(self.scenario.poses[f][:3, 3])
        if len(est) < 10:
            return None
        return ate(np.array(est), np.array(ref))

    def assignments(self):
        """id -> [(nearest ground-truth person, its distance in m)], one per SurvivorArray of
        the clip's second half (a young map is still far from the truth), that map aligned to
        the scenario's world by its latest path before it."""
        paths = list(self.paths.messages)
        found = list(self.survivors.messages)
        out = collections.defaultdict(list)
        for t, msg in found[len(found) // 2:]:
            before = [m for tp, m in paths if tp <= t]
            fit = self.alignment(before[-1]) if before else None
            if fit is None:
                continue
            for s in msg.survivors:
                p = fit.align(np.array([[s.position.x, s.position.y, s.position.z]]))[0]
                f = self.frame_of.get(s.last_seen.to_nsec())
                if f is None or not self.people[f]:
                    continue
                dist = {pid: float(np.linalg.norm(p - q)) for pid, q in self.people[f].items()}
                pid = min(dist, key=dist.get)
                out[s.id].append((pid, dist[pid]))
        return out

    # -- tests ------------------------------------------------------------------------------

    def test_1_survivors_and_markers_in_map(self):
        msgs = self.survivors.all()
        self.assertTrue(msgs, "no survivors message:\n" + self.tail())
        self.assertEqual({m.header.frame_id for m in msgs}, {"map"})
        self.assertGreater(len(msgs[-1].survivors), 0,
                           "no survivor found:\n" + self.lines("survivor_node") + self.tail())
        markers = self.markers.all()
        self.assertTrue(markers, "no survivors/markers message")
        self.assertEqual({mk.header.frame_id for m in markers for mk in m.markers}, {"map"})

    def test_2_a_cylinder_and_a_label_per_survivor(self):
        by_stamp = {m.header.stamp.to_nsec(): m for m in self.survivors.all()}
        last = self.markers.last()
        self.assertIsNotNone(last)
        self.assertEqual(last.markers[0].action, Marker.DELETEALL)
        found = by_stamp[last.markers[0].header.stamp.to_nsec()]
        ids = sorted(s.id for s in found.survivors)
        cylinders = sorted(m.id for m in last.markers if m.type == Marker.CYLINDER)
        labels = {m.id: m.text for m in last.markers if m.type == Marker.TEXT_VIEW_FACING}
        self.assertEqual(cylinders, ids)
        self.assertEqual(sorted(labels), ids)
        for sid, text in labels.items():
            self.assertTrue(text.startswith("S%d " % sid), text)

    def test_3_ids_are_kept(self):
        msgs = self.survivors.all()
        self.assertTrue(msgs)
        first_seen, seen_in = {}, collections.defaultdict(list)
        for k, msg in enumerate(msgs):
            ids = [s.id for s in msg.survivors]
            self.assertEqual(ids, sorted(set(ids)), "ids repeated or out of order")
            for s in msg.survivors:
                # the same track: its first sighting never changes
                self.assertEqual(first_seen.setdefault(s.id, s.first_seen), s.first_seen)
                seen_in[s.id].append(k)
        self.assertEqual(sorted(seen_in), list(range(1, len(seen_in) + 1)))
        for sid, where in seen_in.items():
            # once confirmed, in every later message
            self.assertEqual(where, list(range(where[0], len(msgs))), "S%d dropped" % sid)

    def test_4_each_id_stays_with_one_person(self):
        got = self.assignments()
        self.assertTrue(got, "no survivor could be compared with the ground truth:\n"
                        + self.tail())
        near = {sid: [(p, round(d, 2)) for p, d in pairs] for sid, pairs in got.items()}
        report = ("survivors -> (nearest ground-truth person, m) over the second half, persons "
                  "visible %s: %s; %s" % (sorted(self.visible), near,
                                          self.lines("survivor_node: ")))
        sys.stdout.write(report + "\n")
        for sid, pairs in got.items():
            # within reach of a person, always the same one
            persons = {p for p, d in pairs if d < MATCH_M}
            self.assertLessEqual(len(persons), 1, "S%d changes person: %s" % (sid, report))
        last = {sid: pairs[-1] for sid, pairs in got.items()}
        self.assertTrue(any(d < MATCH_M for _, d in last.values()),
                        "no survivor where a person is: " + report)
        self.assertLessEqual(len(self.survivors.last().survivors), 3 * len(self.visible),
                             report)

    def test_5_recorder_writes_survivors_and_trajectory(self):
        last = self.survivors.last()
        self.assertIsNotNone(last)
        with open(os.path.join(self.out, "latest", "survivors.csv"), newline="") as handle:
            text = handle.read()
        self.assertEqual(text.splitlines()[0], HEADER)
        rows = list(csv.DictReader(text.splitlines()))
        self.assertEqual([int(r["id"]) for r in rows], [s.id for s in last.survivors])
        for r, s in zip(rows, last.survivors):
            want = frames.points_from_map(np.array([s.position.x, s.position.y, s.position.z]))
            got = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
            np.testing.assert_allclose(got, want, atol=2e-3)
            self.assertEqual(int(r["frames_seen"]), s.frames_seen)
            self.assertEqual(r["moving"], "1" if s.moving else "0")
            first, last_frame = int(r["first_frame"]), int(r["last_frame"])
            self.assertEqual(first, self.frame_of[s.first_seen.to_nsec()] - FIRST)
            self.assertTrue(first <= last_frame < FRAMES - FIRST)
        path = self.paths.last()
        rows = np.loadtxt(os.path.join(self.out, "latest", "trajectory_tum.txt"), ndmin=2)
        self.assertEqual(rows.shape, (len(path.poses), 8))
        self.assertTrue(np.all(np.diff(rows[:, 0]) > 0))
        # timestamp = frame index / fps; positions in the first camera's axes
        f0 = self.frame_of[path.poses[0].header.stamp.to_nsec()] - FIRST
        self.assertAlmostEqual(rows[0, 0], f0 / RATE, places=5)
        p = path.poses[-1].pose.position
        np.testing.assert_allclose(rows[-1, 1:4], frames.points_from_map(np.array([p.x, p.y, p.z])),
                                   atol=1e-6)


if __name__ == "__main__":
    rostest.rosrun("rescue_vslam", "test_survivors", SurvivorsTest)
