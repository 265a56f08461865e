
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.evaluation import associate, ate, read_tum, rpe
from rescue_vslam.io.slam_files import ply_text, read_ply_points, tum_text
from rescue_vslam.slam.geometry import (make_T, motion_per_frame, nearest_rotation,
                                        quaternion_to_rotation, rigid, rotation_to_quaternion,
                                        so3_exp, so3_log, umeyama)


def _random_traj(rng, n=40):
    t = np.cumsum(rng.normal(0, 0.3, (n, 3)), axis=0)
    poses = np.tile(np.eye(4), (n, 1, 1))
    for i in range(n):
        poses[i, :3, :3] = so3_exp(rng.normal(0, 0.5, 3))
        poses[i, :3, 3] = t[i]
    return poses


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10 ** 6), scale=st.floats(0.05, 20.0))
def test_umeyama_recovers_random_sim3(seed, scale):
    rng = np.random.default_rng(seed)
    src = rng.normal(0, 2.0, (30, 3))
    R = so3_exp(rng.normal(0, 1.5, 3))
    t = rng.normal(0, 5, 3)
    dst = scale * src @ R.T + t
    s, R_est, t_est = umeyama(src, dst, with_scale=True)
    assert s == pytest.approx(scale, rel=1e-6)
    assert np.allclose(R_est, R, atol=1e-6)
    assert np.allclose(t_est, t, atol=1e-5 * max(1.0, scale))


def test_ate_known_values():
    rng = np.random.default_rng(3)
    gt = rng.normal(0, 3, (50, 3))
    R = so3_exp([0.3, -0.2, 1.0])
    est = (0.37 * gt @ R.T) + np.array([1.0, 2.0, -3.0])
    res = ate(est, gt)
    assert res.rmse < 1e-9
    assert res.scale == pytest.approx(1 / 0.37)
    assert np.allclose(res.align(est), gt, atol=1e-9)
    bumped = est + rng.normal(0, 0.05, est.shape)
    res_noisy = ate(bumped, gt)
    errors = np.linalg.norm(res_noisy.align(bumped) - gt, axis=1)
    assert res_noisy.rmse > 0.01
    assert np.sqrt(np.mean(errors ** 2)) == pytest.approx(res_noisy.rmse)
    # a known error on one axis survives the alignment partly; without scale it is larger
    noisy = gt.copy()
    noisy[:, 0] += np.where(np.arange(50) % 2 == 0, 0.1, -0.1)
    assert ate(noisy, gt).rmse == pytest.approx(0.1, rel=0.05)
    assert ate(0.5 * gt, gt, with_scale=False).rmse > 1.0


@settings(max_examples=40, deadline=None)
@given(w=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_quaternion_and_so3_round_trip(w):
    R = so3_exp(np.array(w))
    assert np.allclose(quaternion_to_rotation(rotation_to_quaternion(R)), R, atol=1e-9)
    assert np.allclose(so3_exp(so3_log(R)), R, atol=1e-7)


@settings(max_examples=40, deadline=None)
@given(w=st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
       t=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3), n=st.integers(1, 30))
def test_motion_per_frame_repeated_gives_the_whole_motion(w, t, n):
    T = make_T(so3_exp(np.array(w)), t)
    step = motion_per_frame(T, n)
    assert np.allclose(np.linalg.matrix_power(step, n), T, atol=1e-9)
    angle = np.linalg.norm(so3_log(step[:3, :3]))
    assert np.isclose(angle * n, np.linalg.norm(w), atol=1e-9)  # the rotation evenly spread


@settings(max_examples=40, deadline=None)
@given(w=st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3),
       noise=st.lists(st.floats(-0.02, 0.02), min_size=9, max_size=9),
       t=st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3))
def test_nearest_rotation_takes_a_drifted_rotation_back_to_so3(w, noise, t):
    R = so3_exp(np.array(w))
    drifted = R + np.array(noise).reshape(3, 3)
    Q = nearest_rotation(drifted)
    assert np.allclose(Q @ Q.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(Q), 1.0, atol=1e-12)
    # the nearest rotation is no further from the drifted matrix than the rotation it came from
    assert np.linalg.norm(Q - drifted) <= np.linalg.norm(R - drifted) + 1e-12
    assert np.allclose(nearest_rotation(R), R, atol=1e-12)  # a rotation is left as it is
    T = rigid(make_T(drifted, t))
    assert np.allclose(T[:3, :3], Q) and np.allclose(T[:3, 3], t) and np.allclose(T[3], [0, 0, 0, 1])


def test_rpe_zero_for_same_and_positive_otherwise():
    rng = np.random.default_rng(1)
    poses = _random_traj(rng)
    assert rpe(poses, poses)["trans_rmse"] < 1e-12
    other = poses.copy()
    other[5:, :3, 3] += 0.2
    assert rpe(other, poses)["trans_rmse"] > 0.01


def test_associate():
    i, j = associate(np.array([0.0, 0.1, 0.2, 0.5]), np.array([0.2001, 0.0, 0.1]))
    assert list(i) == [0, 1, 2]
    assert list(j) == [1, 2, 0]


def test_tum_and_ply_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    poses = _random_traj(rng, 10)
    path = tmp_path / "t.txt"
    path.write_text(tum_text([(i, i * 0.1, T) for i, T in enumerate(poses)]))
    t, back = read_tum(str(path))
    assert np.allclose(t, np.arange(10) * 0.1)
    assert np.allclose(back, poses, atol=1e-6)
    pts = rng.normal(size=(7, 3))
    (tmp_path / "p.ply").write_text(ply_text(pts))
    assert np.allclose(read_ply_points(str(tmp_path / "p.ply")), pts, atol=1e-5)


def test_ate_matches_evo(tmp_path):
    """Our Sim(3) ATE equals evo's APE (align + correct_scale) on the same TUM files."""
    evo_metrics = pytest.importorskip("evo.core.metrics")
    from evo.core import sync
    from evo.core.trajectory import PoseTrajectory3D
    rng = np.random.default_rng(5)
    gt = _random_traj(rng, 60)
    est = gt.copy()
    R = so3_exp([0.2, 0.5, -0.3])
    for T in est:
        T[:3, 3] = 2.5 * R @ T[:3, 3] + np.array([3.0, -1.0, 0.5]) + rng.normal(0, 0.05, 3)
        T[:3, :3] = R @ T[:3, :3]
    stamps = np.arange(60) * 0.1
    (tmp_path / "gt.txt").write_text(tum_text([(i, t, T) for i, (t, T) in enumerate(zip(stamps, gt))]))
    (tmp_path / "est.txt").write_text(tum_text([(i, t, T) for i, (t, T) in enumerate(zip(stamps, est))]))
    t_gt, P_gt = read_tum(str(tmp_path / "gt.txt"))
    t_est, P_est = read_tum(str(tmp_path / "est.txt"))
    ours = ate(P_est[:, :3, 3], P_gt[:, :3, 3]).rmse

    def load(path):  # evo's own TUM reader needs rosbags; its format is these 8 columns
        d = np.loadtxt(path)
        return PoseTrajectory3D(positions_xyz=d[:, 1:4],
                                orientations_quat_wxyz=d[:, [7, 4, 5, 6]], timestamps=d[:, 0])

    ref, e = sync.associate_trajectories(load(str(tmp_path / "gt.txt")),
                                         load(str(tmp_path / "est.txt")))
    e.align(ref, correct_scale=True)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, e))
    theirs = ape.get_statistic(evo_metrics.StatisticsType.rmse)
    assert ours > 0.01
    assert ours == pytest.approx(theirs, abs=1e-6)
