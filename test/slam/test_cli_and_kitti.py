"""The ``slam`` command: output files, summary line, bad input; and the real KITTI frames."""

import argparse
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from slam_helpers import KITTI
from rescue_vslam.errors import InputError
from rescue_vslam.slam.evaluation import read_tum
from rescue_vslam.io.slam_files import read_ply_points
from rescue_vslam.app.slam_cli import add_slam_parser, run_slam_command

import synthetic

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
needs_kitti = pytest.mark.skipif(not os.path.isdir(KITTI), reason="../shared KITTI data absent")


def _args(argv):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="mode")
    add_slam_parser(sub)
    return parser.parse_args(["slam"] + argv)


@pytest.fixture(scope="module")
def small_folder(tmp_path_factory, straight_seq):
    folder = str(tmp_path_factory.mktemp("seq"))
    synthetic.write_sequence(straight_seq, folder)
    return folder


def test_cli_writes_files_and_one_summary_line(small_folder, tmp_path, capsys):
    out = str(tmp_path / "out")
    args = _args([os.path.join(small_folder, "image_l"), "--calib",
                  os.path.join(small_folder, "calib.txt"), "--out", out, "--gt",
                  os.path.join(small_folder, "poses.txt"), "--sync"])
    assert run_slam_command(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    for key in ("frames=50", "keyframes=", "points=", "loops=", "fps=", "ate="):
        assert key in lines[0]
    assert sorted(os.listdir(out)) == ["keyframes_tum.txt", "map_points.ply", "trajectory.png",
                                       "trajectory_tum.txt"]
    t, poses = read_tum(os.path.join(out, "trajectory_tum.txt"))
    assert len(t) >= 45
    assert np.allclose(t * 10, np.round(t * 10), atol=1e-6)  # frame index / 10 fps
    assert len(read_ply_points(os.path.join(out, "map_points.ply"))) > 100
    picture = cv2.imread(os.path.join(out, "trajectory.png"))
    # with --gt: the top view and the error per frame side by side
    assert picture is not None and picture.shape[1] > 1.8 * picture.shape[0]


@pytest.mark.parametrize("case", ["missing", "empty", "unreadable", "sizes", "calib", "badcal",
                                  "config", "patch"])
def test_bad_input_raises_and_writes_nothing(tmp_path, small_folder, case):
    src = os.path.join(small_folder, "image_l")
    calib = os.path.join(small_folder, "calib.txt")
    extra = []
    if case == "missing":
        src = str(tmp_path / "nope")
    elif case == "empty":
        src = str(tmp_path / "empty")
        os.makedirs(src)
    elif case == "unreadable":
        src = str(tmp_path / "bad")
        os.makedirs(src)
        cv2.imwrite(os.path.join(src, "000000.png"), np.zeros((40, 60), np.uint8))
        with open(os.path.join(src, "000001.png"), "w") as handle:
            handle.write("not a png")
    elif case == "sizes":
        src = str(tmp_path / "sizes")
        os.makedirs(src)
        cv2.imwrite(os.path.join(src, "000000.png"), np.zeros((40, 60), np.uint8))
        cv2.imwrite(os.path.join(src, "000001.png"), np.zeros((40, 61), np.uint8))
    elif case == "calib":
        calib = str(tmp_path / "no_calib.txt")
    elif case == "badcal":
        calib = str(tmp_path / "bad_calib.txt")
        with open(calib, "w") as handle:
            handle.write("P0: 1 2 3\n")
    elif case == "config":
        cfg = tmp_path / "c.yaml"
        cfg.write_text("ba_window: 0\n")
        extra = ["--config", str(cfg)]
    elif case == "patch":  # no vocabulary is shipped for this ORB patch
        cfg = tmp_path / "c.yaml"
        cfg.write_text("orb_patch_size: 25\n")
        extra = ["--config", str(cfg)]
    out = tmp_path / "out"
    with pytest.raises(InputError) as info:
        run_slam_command(_args([src, "--calib", calib, "--out", str(out), "--sync"] + extra))
    assert "\n" not in str(info.value)
    assert not out.exists() or not os.listdir(str(out))


def test_cli_runs_with_the_other_shipped_orb_patch(small_folder, tmp_path, capsys):
    """orb_patch_size 23 through --config: the CLI picks the vocabulary shipped for it."""
    cfg = tmp_path / "p23.yaml"
    cfg.write_text("orb_patch_size: 23\norb_edge_threshold: 14\n")
    out = str(tmp_path / "out")
    args = _args([os.path.join(small_folder, "image_l"), "--calib",
                  os.path.join(small_folder, "calib.txt"), "--out", out, "--sync",
                  "--config", str(cfg)])
    assert run_slam_command(args) == 0
    assert "pose=" in capsys.readouterr().out
    assert len(read_tum(os.path.join(out, "trajectory_tum.txt"))[0]) >= 45


def test_module_cli_exit_2_one_line(tmp_path):
    """Through the project's CLI (``python -m rescue_vslam slam``) when it has the sub-command."""
    proc = subprocess.run([sys.executable, "-m", "rescue_vslam", "slam", str(tmp_path / "nope"),
                           "--calib", str(tmp_path / "none.txt"), "--out", str(tmp_path / "o")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    if "invalid choice" in proc.stderr:
        pytest.skip("rescue_vslam.app.cli has no slam sub-command yet")
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "none.txt" in err[0]
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def kitti_runs():
    """The real KITTI 06 frames 0-50: synchronous, and twice threaded (the default)."""
    from rescue_vslam.app.slam_mode import run_slam

    def run(threaded):
        return run_slam(os.path.join(KITTI, "image_l"), os.path.join(KITTI, "calib.txt"),
                        out_dir=None, gt=os.path.join(KITTI, "poses.txt"),
                        overrides={"threaded": threaded}, keep_system=True)
    return {"sync": run(False), "threaded": [run(True), run(True)]}


@needs_kitti
@pytest.mark.parametrize("mode", ["sync", "threaded"])
def test_kitti_pose_ratio_and_ate(kitti_runs, mode):
    """The issue's targets on the real frames: a pose for >= 90 % and ATE <= 0.10 m for the
    default (threaded) run, 0.074 m today. The synchronous run (local BA before the next frame
    instead of one frame later) is another draw of the same chaotic 51-frame run, 0.145 m today:
    its bound is the 0.15 m the other single draws of this clip are held to (dither seeds 11
    and 24 in test_kitti_variants.py); of 60 dithered copies 10 are above 0.12 m and 4 above 0.15 m
    (bench/slam_sets.py). The frame-to-frame essential-matrix VO baseline gets 1.2 m
    (bench/slam_bench.py)."""
    s = kitti_runs["sync"] if mode == "sync" else kitti_runs["threaded"][0]
    assert s["frames"] == 51
    assert s["pose_ratio"] >= 0.9, s["pose_ratio"]
    assert s["ate"] <= (0.15 if mode == "sync" else 0.10), s["ate"]
    assert s["init_frame"] is not None and s["init_frame"] <= 5
    assert s["keyframes"] >= 5


@needs_kitti
def test_kitti_threaded_runs_do_not_depend_on_thread_timing(kitti_runs):
    """Local BA results land at fixed frames, so two threaded runs give the same map."""
    a, b = kitti_runs["threaded"]
    assert a["keyframes"] == b["keyframes"] and a["points"] == b["points"]
    ta, tb = a["system"].trajectory(), b["system"].trajectory()
    assert [i for i, _, _ in ta] == [i for i, _, _ in tb]
    assert max(np.abs(x[2] - y[2]).max() for x, y in zip(ta, tb)) < 1e-9
