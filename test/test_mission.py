"""./rescue mission on a short generated rescue scenario: the files of docs/interfaces.md §6,
SLAM blind to people (mask_people), survivors on the map."""

import csv
import os

import numpy as np
import pytest

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import OrbExtractor, inside_boxes

SURVIVORS_HEADER = "id,x,y,z,first_frame,last_frame,frames_seen,best_confidence,moving"


def test_inside_boxes_counts_edges_and_any_box():
    xy = np.array([[5.0, 5.0], [10.0, 10.0], [10.1, 5.0], [50.0, 50.0]])
    boxes = np.array([[0, 0, 10, 10], [45, 45, 55, 55]])
    assert inside_boxes(xy, boxes).tolist() == [True, True, False, True]
    assert inside_boxes(xy, np.zeros((0, 4))).tolist() == [False] * 4


def test_extractor_drops_keypoints_inside_person_boxes():
    rng = np.random.default_rng(3)
    image = (rng.random((240, 320)) * 255).astype(np.uint8)
    image = np.kron(image[::4, ::4], np.ones((4, 4), dtype=np.uint8))
    camera = PinholeCamera(300.0, 300.0, 159.5, 119.5, 320, 240)
    ex = OrbExtractor(n_features=500)
    box = np.array([[100.0, 40.0, 200.0, 200.0]])
    plain = ex.extract(image, camera)
    masked = ex.extract(image, camera, exclude_boxes=box)
    assert inside_boxes(plain.uv, box).sum() > 20          # the box had keypoints
    assert inside_boxes(masked.uv, box).sum() == 0         # none left inside it
    assert len(masked) > 0.5 * len(plain)                  # the budget went elsewhere


@pytest.fixture(scope="module")
def scenario(tmp_path_factory, vtest_path):
    from rescue_vslam.scenario import generate
    out = str(tmp_path_factory.mktemp("scn") / "s0")
    generate(out, seed=0, frames=60, video=vtest_path)
    return out


def test_mission_writes_every_file_and_places_people(scenario, tmp_path, detector):
    from rescue_vslam.app.mission import run_mission, summary_line
    import json
    info = json.load(open(os.path.join(scenario, "scenario.json")))
    out = str(tmp_path / "mission")
    summary = run_mission(os.path.join(scenario, "images"), os.path.join(scenario, "calib.txt"),
                          out, camera_height_m=info["camera_height_m"], detector=detector,
                          gt=os.path.join(scenario, "poses.txt"), progress=False)
    for name in ("trajectory_tum.txt", "keyframes_tum.txt", "map_points.ply", "survivors.csv",
                 "recommendations.csv", "annotated.mp4", "mission_map.png"):
        assert os.path.getsize(os.path.join(out, name)) > 0, name
    with open(os.path.join(out, "survivors.csv")) as handle:
        rows = list(csv.reader(handle))
    assert ",".join(rows[0]) == SURVIVORS_HEADER
    assert len(rows) - 1 == summary["survivors"]
    line = summary_line(summary)
    for key in ("frames=", "keyframes=", "points=", "loops=", "survivors=", "scale=", "fps="):
        assert key in line
    assert summary["frames"] == 60 and summary["frames_with_pose"] >= 50
    assert summary["ate"] < 0.5          # metres, Sim(3): tracking held on the scenario


def test_survivor_ids_are_drawn_over_their_boxes_only():
    from rescue_vslam.app.mission import label_survivors
    from rescue_vslam.detection.detector import make_detection
    image = np.zeros((240, 320, 3), dtype=np.uint8)
    dets = [make_detection(0, "person", 0.9, 40, 60, 80, 200),
            make_detection(0, "person", 0.8, 200, 60, 240, 200)]
    assert label_survivors(image, dets, {}) is image
    out = label_survivors(image, dets, {1: 7})
    assert image.max() == 0                              # the frame itself is unchanged
    drawn = np.argwhere(out.max(axis=2) > 0)
    assert len(drawn) > 0
    assert drawn[:, 1].min() >= 195 and 120 < drawn[:, 0].min() and drawn[:, 0].max() <= 200
    # inside the bottom of the second box only


def test_slam_mode_with_a_camera_height_is_metric(scenario, tmp_path):
    # ./rescue slam --camera-height: the outputs in metres, from the final map's floor
    import json
    from rescue_vslam.app.slam_mode import run_slam, summary_line
    from rescue_vslam.slam.evaluation import read_tum
    info = json.load(open(os.path.join(scenario, "scenario.json")))
    out = str(tmp_path / "slam")
    summary = run_slam(os.path.join(scenario, "images"), os.path.join(scenario, "calib.txt"),
                       out, gt=os.path.join(scenario, "poses.txt"),
                       overrides={"camera_height_m": info["camera_height_m"], "threaded": False})
    assert summary["metric"], "no floor found in the map"
    assert abs(summary["scale_error"]) < 0.05
    assert summary["ate_se3"] < 0.10                     # metres, no scale fitted
    assert "scale=" in summary_line(summary) and "ate_se3=" in summary_line(summary)
    # the files are the scaled ones
    _, poses = read_tum(os.path.join(out, "trajectory_tum.txt"))
    raw = run_slam(os.path.join(scenario, "images"), os.path.join(scenario, "calib.txt"), None,
                   overrides={"threaded": False})
    assert not raw["metric"] and raw["scale"] == 1.0
    assert len(poses) == raw["frames_with_pose"]


def test_mission_map_labels_cover_no_disc_and_no_other_label():
    """Survivors standing close together on a wide map: every "#id conf" label is drawn where
    it hides no survivor's disc and no other label, and inside the plot."""
    import numpy as np
    from rescue_vslam.survivors.tracker import Survivor
    from rescue_vslam.viz.mission_map import DISC_PT, mission_map_figure
    rng = np.random.default_rng(5)
    trajectory = [(i, 0.1 * i, np.eye(4)) for i in range(20)]
    for i, (_, _, T) in enumerate(trajectory):
        T[:3, 3] = (0.0, 0.0, 0.5 * i)
    people = [(2.0, 4.0), (2.25, 4.2), (1.8, 4.25), (2.1, 3.75), (6.0, 9.0), (6.2, 9.1)]
    survivors = [Survivor(k + 1, np.array([x, 0.0, z]), 0, 10, 10, 0.5 + 0.05 * k, k == 2)
                 for k, (x, z) in enumerate(people)]
    points = rng.uniform(-2, 10, size=(500, 3))
    fig = mission_map_figure(trajectory, points, survivors)
    fig.canvas.draw()
    ax = fig.axes[0]
    renderer = fig.canvas.get_renderer()
    labels = [t for t in ax.texts if t.get_text().strip().startswith("#")]
    assert sorted(int(t.get_text().split()[0][1:]) for t in labels) == [1, 2, 3, 4, 5, 6]
    boxes = [t.get_window_extent(renderer) for t in labels]
    r = 0.5 * DISC_PT * fig.dpi / 72.0
    frame = ax.get_window_extent()
    for i, b in enumerate(boxes):
        assert frame.x0 - 1 <= b.x0 and b.x1 <= frame.x1 + 1
        assert frame.y0 - 1 <= b.y0 and b.y1 <= frame.y1 + 1
        for s in survivors:
            cx, cy = ax.transData.transform((s.position[0], s.position[2]))
            # the disc's circle against the label's box: the nearest box point is outside it
            nx, ny = min(max(cx, b.x0), b.x1), min(max(cy, b.y0), b.y1)
            assert (nx - cx) ** 2 + (ny - cy) ** 2 >= (0.9 * r) ** 2, (labels[i].get_text(), s.id)
        for j in range(i):
            o = boxes[j]
            assert min(b.x1, o.x1) - max(b.x0, o.x0) <= 0.5 or \
                min(b.y1, o.y1) - max(b.y0, o.y0) <= 0.5, (labels[i].get_text(),
                                                           labels[j].get_text())


def test_mission_map_says_where_the_robot_was_last_seen_when_lost():
    from rescue_vslam.viz.mission_map import end_label, mission_map_figure
    import numpy as np
    trajectory = [(i, 0.1 * i, np.eye(4)) for i in range(204)]
    assert end_label(trajectory, 204) == ("now", True)
    assert end_label(trajectory, None) == ("now", True)
    label, here = end_label(trajectory, 400)
    assert not here and label == "last pose (frame 203; lost for the last 196 of 400 frames)"
    fig = mission_map_figure(trajectory, np.zeros((0, 3)), [], frames=400)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert label in legend and "now" not in legend
