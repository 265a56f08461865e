"""The generated evaluation set (bench/evalset/): each generator is deterministic per seed, its
ground truth agrees with what it renders (a face's centre, projected with the ground-truth
pose, lands on that face at its depth; the trajectory turns by the curve asked for; a turn on
the spot turns without moving), the folders it writes read back as the ./rescue slam code
reads the KITTI clip; and the bench's arithmetic (ATE % of path, pose %, mean / worst,
ratios) and its bad-input handling. Small and short inputs only: a few seconds in all."""

import math
import os

import numpy as np
import pytest

from bench import evalset_bench as eb
from bench.evalset import boxworld as bw
from bench.evalset import indoor, orbslam3, road, sequences as sq

SMALL = bw.Camera(160.0, 160.0, 99.5, 59.5, 200, 120)


@pytest.fixture(scope="module")
def small_road():
    return road.build(road.RoadSpec(seed=5, curves=(90.0,), speed=(8.0, 10.0), fps=5.0,
                                    frames=100, camera="vga"))


def test_the_road_is_the_same_for_a_seed_and_differs_between_seeds(small_road):
    again = road.build(road.RoadSpec(seed=5, curves=(90.0,), speed=(8.0, 10.0), fps=5.0,
                                     frames=100, camera="vga"))
    other = road.build(road.RoadSpec(seed=6, curves=(90.0,), speed=(8.0, 10.0), fps=5.0,
                                     frames=10, camera="vga"))
    assert np.array_equal(small_road.poses, again.poses)
    assert np.array_equal(road.frame(small_road, 30), road.frame(again, 30))
    assert not np.array_equal(small_road.poses[9], other.poses[9])
    assert len(small_road.world.faces) != len(other.world.faces) or \
        not np.allclose(small_road.world.faces[0].origin, other.world.faces[0].origin)


def test_the_drive_turns_by_the_curve_asked_for_and_stays_on_its_lane(small_road):
    p = small_road.poses
    assert np.allclose(p[0], np.eye(4))
    assert small_road.curve_deg == pytest.approx([90.0], abs=0.01)
    assert road.total_turn_deg(p) == pytest.approx(90.0, abs=1.0)
    for T in p[::10]:
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    raw = small_road.raw_poses
    assert np.abs(raw[:, 1, 3] + road.CAMERA_HEIGHT).max() < 0.011   # 1 cm of bounce
    step = np.linalg.norm(np.diff(p[:, :3, 3], axis=0), axis=1)
    assert step.max() < 10.0 / 5.0 + 1e-6           # never faster than the top speed
    # the raw (render-world) camera is LANE right of the centre line all along
    for T in small_road.raw_poses[::10]:
        d = np.linalg.norm(small_road.centre - T[[0, 2], 3][None, :], axis=1).min()
        assert d == pytest.approx(road.LANE, abs=0.1)


def test_a_face_centre_projected_with_the_ground_truth_lands_on_that_face(small_road):
    """The renderer and the ground truth agree: where a visible face's centre projects, the
    rendered pixel belongs to that face (or to something nearer) at the centre's depth."""
    T = small_road.raw_poses[20]
    world = small_road.world
    _, depth, owner = bw.render(world, SMALL, T, depth_out=True)
    hits = checked = 0
    for i, fc in enumerate(world.faces):
        centre = fc.origin + 0.5 * fc.u + 0.5 * fc.v
        n = np.cross(fc.u, fc.v)
        ray = centre - T[:3, 3]
        if np.dot(-ray, n) <= 0.3 * np.linalg.norm(ray) * np.linalg.norm(n):
            continue      # back faces, and faces seen edge-on (a pixel spans much depth)
        (u, v), = bw.project(SMALL, T, centre[None, :])[0]
        z = bw.project(SMALL, T, centre[None, :])[1][0]
        if not (z > 1.0 and 2 <= u < SMALL.width - 2 and 2 <= v < SMALL.height - 2):
            continue
        px, py = int(round(u)), int(round(v))
        checked += 1
        assert depth[py, px] <= z * 1.01 + 0.05       # nothing is drawn behind it
        if owner[py, px] == i:
            hits += 1
            assert depth[py, px] == pytest.approx(z, rel=0.02, abs=0.05)
    assert checked >= 10 and hits >= 5


SPIN = indoor.IndoorSpec(seed=3, kind="spin", spin_deg=360.0, frames=160)


@pytest.fixture(scope="module")
def spin():
    return indoor.build(SPIN)


def test_an_indoor_spin_turns_round_on_the_spot(spin):
    a = spin
    assert np.allclose(a.poses[0], np.eye(4))
    # a whole turn round on the spot: somewhere >= 330 degrees turned within 2 cm
    f = a.poses[:, :3, 2]
    yaw = np.degrees(np.unwrap(np.arctan2(f[:, 0], f[:, 2])))
    xyz = a.poses[:, :3, 3]
    best = 0.0
    for i in range(len(yaw)):
        j = i
        while j + 1 < len(yaw) and np.linalg.norm(xyz[j + 1] - xyz[i]) < 0.02:
            j += 1
        best = max(best, abs(yaw[j] - yaw[i]))
    assert best >= 330.0
    # the world poses are the plan's positions and yaws seen from the first camera
    d = a.positions[60] - a.positions[0]
    assert np.linalg.norm(xyz[60, [0, 2]]) == pytest.approx(np.linalg.norm(d), abs=1e-9)
    assert yaw[60] - yaw[0] == pytest.approx(math.degrees(a.yaws[60] - a.yaws[0]), abs=1e-6)


def test_the_set_has_twenty_sequences_of_both_kinds_sizes_and_rates():
    names = [e.name for e in sq.SEQUENCES]
    assert len(names) >= 20 and len(set(names)) == len(names)
    fam = {e.family for e in sq.SEQUENCES}
    assert fam == {"road", "indoor"}
    assert {e.spec.fps for e in sq.SEQUENCES} == {5.0, 10.0}
    assert {e.spec.camera for e in sq.SEQUENCES if e.family == "road"} == {"kitti", "vga"}
    assert len({e.spec.seed for e in sq.SEQUENCES if e.family == "road"}) == \
        sum(1 for e in sq.SEQUENCES if e.family == "road")
    assert set(sq.QUICK) <= set(names)
    e = sq.entry("road_c90")
    assert sq.stamp(e) != sq.stamp(sq.Entry(e.name, e.family, e.spec._replace(seed=99)))
    with pytest.raises(ValueError, match="unknown evalset sequence"):
        sq.entry("road_nope")


def test_a_written_sequence_reads_back_like_the_kitti_clip_and_is_the_same_again(tmp_path, spin):
    """Written by a second build of the spin fixture's spec: the same frames and poses."""
    from rescue_vslam.slam.camera import load_calibration
    from rescue_vslam.slam.evaluation import read_kitti_poses
    import cv2
    e = sq.Entry("t", "indoor", SPIN)
    out = str(tmp_path / "t")
    info = sq.write_sequence(e, out, frames=4)
    files = sorted(os.listdir(os.path.join(out, "image_l")))
    assert files == ["%06d.png" % k for k in range(4)]
    img = cv2.imread(os.path.join(out, "image_l", files[2]), cv2.IMREAD_UNCHANGED)
    assert img.shape == (480, 640) and img.dtype == np.uint8 and img.std() > 10
    assert np.array_equal(img, indoor.frame(spin, 2))
    cam = load_calibration(os.path.join(out, "calib.txt"))
    assert (cam.fx, cam.cx, cam.cy) == pytest.approx((500.0, 319.5, 239.5))
    gt = read_kitti_poses(os.path.join(out, "poses.txt"))
    assert gt.shape == (4, 4, 4) and np.allclose(gt, spin.poses[:4], atol=1e-8)
    assert info["frames"] == 4 and info["stamp"] == sq.stamp(e)
    assert sq.is_current(e, str(tmp_path))
    assert not sq.is_current(sq.Entry("t", "indoor", SPIN._replace(seed=2)), str(tmp_path))
    assert sq.read_info(out)["family"] == "indoor"


def _straight(n=11, length=10.0):
    gt = np.tile(np.eye(4), (n, 1, 1))
    gt[:, 2, 3] = np.linspace(0.0, length, n)
    return gt


def test_ate_percent_of_path_pose_percent_and_the_summary():
    gt = _straight()
    # any similarity of the truth scores zero
    S = np.eye(4)
    S[:3, :3] = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]) * 3.0
    S[:3, 3] = [5, -2, 1]
    exact = {k: S @ gt[k] for k in range(11)}
    r = eb.score(exact, gt, 11)
    assert r["ate_m"] < 1e-9 and r["pose_pct"] == 100.0 and r["path_m"] == pytest.approx(10.0)
    # a zig-zag of 0.1 m about the line: 0.1 m RMSE, 1 % of the 10 m path; frames 0 and 10
    # missing: the path is the 8 m between frames 1 and 9, pose 9 of 11
    zig = {}
    for k in range(1, 10):
        T = gt[k].copy()
        T[0, 3] = 0.1 if k % 2 else -0.1
        zig[k] = T
    r = eb.score(zig, gt, 11)
    assert r["with_pose"] == 9 and r["pose_pct"] == pytest.approx(100 * 9 / 11)
    assert r["path_m"] == pytest.approx(8.0)
    assert r["ate_m"] == pytest.approx(0.1, rel=0.02)
    assert r["ate_pct"] == pytest.approx(100 * r["ate_m"] / 8.0)
    assert np.isnan(eb.score({0: gt[0], 1: gt[1]}, gt, 11)["ate_pct"])   # under 3 poses
    assert eb._lost_frames(11, zig) == [[0, 0], [10, 10]]
    rows = [{"ours": {"ate_pct": 0.2, "pose_pct": 100.0, "fps": 10.0}},
            {"ours": {"ate_pct": 1.4, "pose_pct": 50.0, "fps": 20.0}},
            {"ours": {"ate_pct": float("nan"), "pose_pct": 0.0, "fps": 30.0}},
            {"ours": {"skipped": "no"}}]
    s = eb.summarise(rows, "ours")
    assert s["sequences"] == 3 and s["no_ate"] == 1
    assert s["ate_mean_pct"] == pytest.approx(0.8) and s["ate_worst_pct"] == pytest.approx(1.4)
    assert s["pose_mean_pct"] == pytest.approx(50.0) and s["pose_worst_pct"] == 0.0
    q = eb.ratios({"ate_pct": 0.5, "pose_pct": 100.0, "fps": 10.0},
                  {"ate_pct": 1.0, "pose_pct": 50.0, "fps": 40.0})
    assert q == {"ate": 0.5, "pose": 2.0, "fps": 0.25}
    assert eb.ratios(rows[0]["ours"], {"skipped": "no venv"}) == {}


def test_orbslam3_settings_poses_and_a_missing_venv_are_handled(monkeypatch, tmp_path):
    K = np.array([[707.0, 0, 601.5], [0, 707.0, 183.0], [0, 0, 1]])
    text = orbslam3.settings_yaml(K, 1226, 370, 5.0)
    assert text.startswith("%YAML:1.0\n")
    assert "Camera.fx: 707.0\n" in text and "Camera.width: 1226\n" in text
    assert "Camera.fps: 5.0\n" in text and "ORBextractor.nFeatures: 2000\n" in text
    T = orbslam3.quaternion_pose([1, 2, 3, 0, 0, math.sin(0.25), math.cos(0.25)])
    assert T[:3, 3].tolist() == [1, 2, 3]
    assert math.degrees(math.atan2(T[1, 0], T[0, 0])) == pytest.approx(28.6479, abs=1e-3)
    monkeypatch.setattr(orbslam3, "VENV", str(tmp_path / "no_venv"))
    got = orbslam3.run(str(tmp_path), K, (1226, 370), 10.0)
    assert "skipped" in got and "no_venv" in got["skipped"]
    monkeypatch.setattr(orbslam3, "VOCAB", str(tmp_path / "no_vocab.txt"))
    assert "vocabulary not found" in orbslam3.ensure_venv()


def test_the_bench_names_an_unknown_sequence_in_one_line(capsys):
    assert eb.main(["--only", "road_c90,nope"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: unknown evalset sequence 'nope'")


def test_what_orbslam3_wrote_before_dying_is_kept(monkeypatch, tmp_path):
    """ORB-SLAM3 segfaults saving a map without keyframes (seen on road_c90_dusk): the
    runner writes its per-frame record first, and run() keeps it with the exit code."""
    import sys
    fake = tmp_path / "runner.py"
    fake.write_text("import json, sys\n"
                    "out = sys.argv[6]\n"
                    "json.dump({'frames': 3, 'track_s': 0.5, 'setup_s': 0.1, 'states': ['OK'] * 3,\n"
                    "           'poses': {'1': [0, 0, 1, 0, 0, 0, 1]}, 'saved': False}, open(out, 'w'))\n"
                    "print('Fail to track local map!')\n"
                    "sys.exit(3)\n")
    monkeypatch.setattr(orbslam3, "RUNNER", str(fake))
    monkeypatch.setattr(orbslam3, "venv_python", lambda: sys.executable)
    got = orbslam3.run(str(tmp_path), np.eye(3), (10, 10), 10.0)
    assert got["exit_code"] == 3 and got["frames"] == 3 and got["fail_to_track_local_map"] == 1
    assert list(got["poses"]) == [1] and np.allclose(got["poses"][1][:3, 3], [0, 0, 1])
