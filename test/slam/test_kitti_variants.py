"""The held-out variants of the KITTI clip (bench/kitti_variants.py): their geometry is exact
(a point seen in the original lands where the transform says in the variant), the folders they
write read back as the transform says, and SLAM on a few of them stays far from failure."""

import os

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from slam_helpers import KITTI
import synthetic

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
from bench import kitti_variants as kv

from rescue_vslam.slam.camera import load_calibration
from rescue_vslam.slam.evaluation import read_kitti_poses

W, H = 1226, 370
K0 = kv.Intrinsics(707.0912, 707.0912, 601.8873, 183.1104)


def _project(k, T_wc, X):
    T_cw = np.linalg.inv(T_wc)
    Xc = X @ T_cw[:3, :3].T + T_cw[:3, 3]
    return np.c_[k.fx * Xc[:, 0] / Xc[:, 2] + k.cx, k.fy * Xc[:, 1] / Xc[:, 2] + k.cy]


def _expected_pixels(uv, parts):
    u, v = uv[:, 0].copy(), uv[:, 1].copy()
    if "mirror" in parts:
        u = W - 1 - u
    width = W
    if "crop" in parts:
        u -= kv.CROP_PX
        width -= 2 * kv.CROP_PX
    if "small" in parts:
        nw, nh = kv.scaled_size(width, H)
        u = (u + 0.5) * nw / width - 0.5
        v = (v + 0.5) * nh / H - 0.5
    return np.c_[u, v]


@settings(max_examples=60, deadline=None)
@given(yaw=st.floats(-3.0, 3.0), tx=st.floats(-50, 50), tz=st.floats(-50, 50),
       seed=st.integers(0, 10 ** 6),
       parts=st.sets(st.sampled_from(["mirror", "crop", "small"])))
def test_a_world_point_lands_where_the_transform_says(yaw, tx, tz, seed, parts):
    parts = sorted(parts)
    T_wc = synthetic.look_pose(np.array([tx, 0.3, tz]), yaw, 0.05)
    rng = np.random.default_rng(seed)
    Xc = np.c_[rng.uniform(-8, 8, 20), rng.uniform(-2, 2, 20), rng.uniform(3, 60, 20)]
    X = Xc @ T_wc[:3, :3].T + T_wc[:3, 3]
    uv = _project(K0, T_wc, X)
    k2, w2, h2 = kv.transform_intrinsics(K0, W, H, parts)
    T2 = kv.transform_pose(T_wc, parts)
    X2 = X @ kv.MIRROR[:3, :3].T if "mirror" in parts else X
    assert np.allclose(T2[:3, :3] @ T2[:3, :3].T, np.eye(3)) and np.linalg.det(T2[:3, :3]) > 0
    assert np.allclose(_project(k2, T2, X2), _expected_pixels(uv, parts), atol=1e-6)
    exp_w = W - 2 * kv.CROP_PX if "crop" in parts else W
    assert (w2, h2) == (kv.scaled_size(exp_w, H) if "small" in parts else (exp_w, H))


def _fake_kitti(folder, n=6):
    """A KITTI-style folder of n rendered frames of the synthetic room: images, poses, P0."""
    seq = synthetic.make_sequence(synthetic.straight_poses(n), seed=3, noise=0.0)
    synthetic.write_sequence(seq, folder)
    return seq


def test_make_variant_writes_what_the_transform_says(tmp_path):
    src = str(tmp_path / "src")
    seq = _fake_kitti(src)
    paths = kv.make_variant(src, "reverse+5hz+mirror", str(tmp_path / "v"))
    files = sorted(os.listdir(paths["images"]))
    order = kv.frame_order(6, ["reverse", "5hz"])
    assert order == [5, 3, 1] and len(files) == 3
    for j, i in enumerate(order):
        img = cv2.imread(os.path.join(paths["images"], files[j]), cv2.IMREAD_GRAYSCALE)
        assert np.array_equal(img, seq.images[i][:, ::-1])
    cam = load_calibration(paths["calib"])
    assert cam.cx == pytest.approx(synthetic.WIDTH - 1 - synthetic.CX)
    assert cam.fx == pytest.approx(synthetic.FX)
    gt = read_kitti_poses(paths["poses"])
    for j, i in enumerate(order):
        assert np.allclose(gt[j], kv.MIRROR @ seq.poses[i] @ kv.MIRROR, atol=1e-8)


def test_photometric_variant_is_deterministic_and_changes_the_image(tmp_path):
    src = str(tmp_path / "src")
    seq = _fake_kitti(src, n=2)
    a = kv.make_variant(src, "photo", str(tmp_path / "a"))
    b = kv.make_variant(src, "photo", str(tmp_path / "b"))
    ia = cv2.imread(os.path.join(a["images"], "000000.png"), cv2.IMREAD_GRAYSCALE)
    ib = cv2.imread(os.path.join(b["images"], "000000.png"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(ia, ib)
    assert ia.mean() > seq.images[0].mean() + 10  # gamma 0.6 brightens


def test_dither_moves_pixels_by_at_most_one_level_and_depends_on_the_seed(tmp_path):
    src = str(tmp_path / "src")
    seq = _fake_kitti(src, n=2)
    got = []
    for seed in (1, 2):
        paths = kv.make_variant(src, "dither", str(tmp_path / ("d%d" % seed)), seed=seed)
        got.append(cv2.imread(os.path.join(paths["images"], "000000.png"), cv2.IMREAD_GRAYSCALE))
    diff = got[0].astype(int) - seq.images[0].astype(int)
    assert np.abs(diff).max() == 1 and np.count_nonzero(diff) > diff.size // 2
    assert not np.array_equal(got[0], got[1])


def test_unknown_variant_part_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown variant part 'upside'"):
        kv.make_variant(str(tmp_path), "reverse+upside", str(tmp_path / "v"))


@pytest.mark.skipif(not os.path.isdir(KITTI), reason="../shared KITTI data absent")
@pytest.mark.parametrize("name", ["reverse", "mirror", "photo"])
def test_slam_on_held_out_variants_stays_far_from_failure(name, tmp_path):
    """Sequences nothing was tuned on, each as it is and with two seeds of +-1 grey level of
    dither (three draws of one chaotic run, as bench/slam_sets.py runs them): a pose for >= 90 %
    of frames in every run, no run beyond 4x the 0.10 m target, and their mean within 2x (the
    benchmark reports the exact figures for all ten variants)."""
    from rescue_vslam.app.slam_mode import run_slam
    ates = []
    for seed in (0, 41, 42):
        paths = kv.make_variant(KITTI, name if seed == 0 else name + "+dither",
                                str(tmp_path / ("%s%d" % (name, seed))), seed=seed)
        summary = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"])
        assert summary["pose_ratio"] >= 0.9, (seed, summary["pose_ratio"])
        ates.append(summary["ate"])
    assert max(ates) <= 0.40, ates
    assert np.mean(ates) <= 0.20, ates


@pytest.mark.skipif(not os.path.isdir(KITTI), reason="../shared KITTI data absent")
def test_slam_on_the_dithered_clip_is_accurate_on_average(tmp_path):
    """One run of the clean clip is one draw (0.038 m); with +-1 grey level of noise the ATE
    moves between runs (0.07-0.15 m measured): the mean of three seeds guards the typical
    accuracy, not a lucky draw."""
    from rescue_vslam.app.slam_mode import run_slam
    ates = []
    for seed in kv.DITHER_SEEDS[:3]:
        paths = kv.make_variant(KITTI, "dither", str(tmp_path / ("d%d" % seed)), seed=seed)
        summary = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"])
        assert summary["pose_ratio"] >= 0.9
        ates.append(summary["ate"])
    assert np.mean(ates) <= 0.15


@pytest.mark.skipif(not os.path.isdir(KITTI), reason="../shared KITTI data absent")
def test_slam_refuses_the_wrong_two_view_model_of_dither_seed_11(tmp_path):
    """On this copy of the clip the fundamental matrix of frames 0 and 3 was wrong (translation
    43 deg off; the best motion explained 65 of its 204 inliers) and the run ended 7.9 m off;
    the initialiser now asks the motion to explain half the model's inliers. Checked where the
    choice shows, the first two keyframes' motion against the ground truth's (77 deg off and
    8.9 m ATE with that check turned off), not through the rest of the run's ATE."""
    from rescue_vslam.slam.geometry import inv_T
    from rescue_vslam.app.slam_mode import run_slam
    paths = kv.make_variant(KITTI, "dither", str(tmp_path / "d11"), seed=11)
    summary = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"],
                       keep_system=True)
    gt = read_kitti_poses(paths["poses"])
    # the first two keyframes: the first (never culled) and the one at the map's start
    system = summary["system"]
    pose = {i: T for i, _, T in system.trajectory()}
    i0, i1 = system.keyframe_trajectory()[0][0], system.status().init_frame
    t_est = (inv_T(pose[i1]) @ pose[i0])[:3, 3]
    t_gt = (inv_T(gt[i1]) @ gt[i0])[:3, 3]
    cos = t_est @ t_gt / np.linalg.norm(t_est) / np.linalg.norm(t_gt)
    assert np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) < 5.0
    assert summary["pose_ratio"] >= 0.9
    assert summary["ate"] <= 1.0


@pytest.mark.skipif(not os.path.isdir(KITTI), reason="../shared KITTI data absent")
def test_slam_replaces_a_reference_frame_no_model_fits_any_more(tmp_path):
    """On this copy the matches to frame 0 thinned out until no two-view model fitted them
    (fundamental-matrix inliers 603 -> 46 by frame 12), and the initialiser kept frame 0 as its
    reference until it was 20 frames old: the map started at frame 25, a pose for 53 % of the
    frames. A new reference as soon as no model fits starts it at frame 14 (75 %)."""
    from rescue_vslam.app.slam_mode import run_slam
    paths = kv.make_variant(KITTI, "dither", str(tmp_path / "d24"), seed=24)
    summary = run_slam(paths["images"], paths["calib"], out_dir=None, gt=paths["poses"])
    assert summary["pose_ratio"] >= 0.7
    assert summary["ate"] <= 0.15
