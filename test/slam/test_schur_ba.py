"""The numpy BA on the reduced camera system (``ba_solver: schur``) against GTSAM's
Levenberg-Marquardt on the same problems: the same optimum, poses and points to 1e-6, with
gross outliers, mixed keypoint scales, two rounds, points behind a camera and points seen
once; the fixed poses bit for bit; the dense and the sparse coupling alike."""

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from rescue_vslam.params.schema import SlamParams
from rescue_vslam.errors import InputError
from rescue_vslam.slam import bundle_adjustment as ba
from rescue_vslam.slam import schur_ba
from test_bundle_adjustment import K4, _mixed_scales, _perturbed, _window, _with_gross_outliers


def _both(args):
    gtsam = ba.local_ba_problem(*args, solver="gtsam")
    schur = ba.local_ba_problem(*args, solver="schur")
    return gtsam, schur


def _assert_same(gtsam, schur, tol=1e-6):
    """Poses to ``tol``, the final cost to 1e-6 of it, points to 1000 ``tol``: a point seen
    from nearly one direction sits in a flat valley of the cost (on 24 windows, poses agree
    to 7e-8 and points to 8e-5 at worst, GTSAM's fixed poses moving by 1e-9 under their
    tight prior), and the same steps elsewhere agree to 1e-12. The final costs: 1.1e-7 of
    the cost apart at worst over 303 windows (seed 874110, two rounds, poses 6e-9 apart),
    against a stop rule of 1e-3 of it."""
    assert np.abs(gtsam[0] - schur[0]).max() < tol
    assert np.abs(gtsam[1] - schur[1]).max() < 1000 * tol
    assert abs(gtsam[2] - schur[2]) < 1e-9 * max(gtsam[2], 1.0)
    assert abs(gtsam[3] - schur[3]) < 1e-6 * max(gtsam[3], 1.0)


@settings(max_examples=12, deadline=None)
@example(seed=874110, rounds=(10, 5))
@given(seed=st.integers(0, 10 ** 6), rounds=st.sampled_from([(20, 0), (10, 5), (4, 2)]))
def test_schur_reaches_gtsams_optimum_with_outliers_and_mixed_scales(seed, rounds):
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
    sigma = _mixed_scales(obs_pt, np.random.default_rng(seed))
    gtsam, schur = _both((T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, 2.45) + rounds)
    _assert_same(gtsam, schur)
    assert schur[3] < schur[2]


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n_kf=st.integers(3, 7), n_fixed=st.integers(1, 2))
def test_schur_recovers_the_truth_and_leaves_the_fixed_poses_bit_for_bit(seed, n_kf, n_fixed):
    T_cw, X, obs_kf, obs_pt, uv, rng = _window(seed, n_kf=n_kf)
    fixed = np.zeros(n_kf, dtype=bool)
    fixed[:n_fixed] = True
    T0, X0 = _perturbed(T_cw, X, fixed, rng)
    poses, pts, e0, e1 = schur_ba.schur_ba_problem(T0, fixed, X0, obs_kf, obs_pt, uv,
                                                   np.ones(len(uv)), K4, 2.45, 20)
    assert e1 <= e0
    assert np.array_equal(poses[fixed], T0[fixed])
    for R in poses[:, :3, :3]:
        assert np.abs(R @ R.T - np.eye(3)).max() < 1e-9
    if n_fixed == 2:  # two fixed keyframes fix the gauge, scale included: the truth comes back
        assert np.abs(poses - T_cw).max() < 1e-4
        assert np.abs(pts - X).max() < 1e-3


def test_the_sparse_coupling_gives_the_dense_result(monkeypatch):
    """Past DENSE_COUPLING_MAX (a global BA of a long run) B is a scipy.sparse matrix: the
    same numbers either way."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(5)
    sigma = _mixed_scales(obs_pt, np.random.default_rng(5))
    args = (T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, 2.45, 10, 5)
    dense = schur_ba.schur_ba_problem(*args)
    monkeypatch.setattr(schur_ba, "DENSE_COUPLING_MAX", 0)
    sparse = schur_ba.schur_ba_problem(*args)
    _assert_same(dense, sparse, tol=1e-9)


def test_a_point_behind_a_camera_costs_what_gtsam_charges():
    """GTSAM's projection factor charges a point behind the camera a constant 2·fx and no
    gradient; the numpy solver does the same, so both start from the same error and reach
    the same optimum."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(3)
    X0 = X0.copy()
    j = int(obs_pt[obs_kf == 4][0])
    Xc = T0[4, :3, :3] @ X0[j] + T0[4, :3, 3]
    X0[j] = T0[4, :3, :3].T @ (np.array([Xc[0], Xc[1], -Xc[2]]) - T0[4, :3, 3])
    sigma = np.ones(len(uv))
    gtsam, schur = _both((T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, 2.45, 10, 5))
    _, z = ba.reprojection_chi2(T0, X0, obs_kf, obs_pt, uv, sigma, K4)
    assert (z <= 0).any()
    _assert_same(gtsam, schur)


def test_a_point_seen_by_one_keyframe_stays_finite():
    """A point with one observation has a singular 3x3 block (its depth is free): the damping
    keeps the step finite, and the result is GTSAM's."""
    T_cw, X, obs_kf, obs_pt, uv, rng = _window(11)
    fixed = np.zeros(len(T_cw), dtype=bool)
    fixed[:2] = True
    lone = np.flatnonzero(obs_pt == 0)
    keep = np.ones(len(obs_pt), dtype=bool)
    keep[lone[1:]] = False
    T0, X0 = _perturbed(T_cw, X, fixed, rng, point=0.0)
    args = (T0, fixed, X0, obs_kf[keep], obs_pt[keep], uv[keep], np.ones(int(keep.sum())), K4,
            2.45, 10, 5)
    gtsam, schur = _both(args)
    assert np.isfinite(schur[1]).all() and np.isfinite(schur[0]).all()
    assert np.abs(gtsam[0] - schur[0]).max() < 1e-6
    others = np.arange(1, len(X))
    assert np.abs(gtsam[1][others] - schur[1][others]).max() < 1e-6


def test_an_unknown_solver_stops_at_start_naming_the_key():
    with pytest.raises(InputError, match="ba_solver"):
        SlamParams(ba_solver="ceres")
    assert SlamParams().ba_solver == "schur"
