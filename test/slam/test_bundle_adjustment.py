"""Local bundle adjustment (GTSAM, Huber) on windows with known truth: it recovers the free
poses and the points, holds the fixed poses, and shrugs off gross outliers, better still with
a second round that leaves them out."""

import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam import bundle_adjustment as ba
from rescue_vslam.slam.geometry import camera_centre
from slam_helpers import pose_from_rotvec

K4 = (500.0, 500.0, 320.0, 240.0)


def _window(seed, n_kf=6, n_pt=150):
    """Keyframes stepping sideways and forwards past points 5-12 m ahead; every point seen by
    every keyframe that has it in view (640x480)."""
    rng = np.random.default_rng(seed)
    T_cw = np.array([pose_from_rotvec(rng.normal(0, 0.02, 3), [-0.15 * i, 0.02 * i, -0.2 * i])
                     for i in range(n_kf)])
    X = np.c_[rng.uniform(-2, 2, n_pt), rng.uniform(-1.5, 1.5, n_pt), rng.uniform(5, 12, n_pt)]
    obs_kf, obs_pt, uv = [], [], []
    for i, T in enumerate(T_cw):
        Xc = X @ T[:3, :3].T + T[:3, 3]
        u = K4[0] * Xc[:, 0] / Xc[:, 2] + K4[2]
        v = K4[1] * Xc[:, 1] / Xc[:, 2] + K4[3]
        seen = (Xc[:, 2] > 0) & (u >= 0) & (u < 640) & (v >= 0) & (v < 480)
        for j in np.flatnonzero(seen).tolist():
            obs_kf.append(i)
            obs_pt.append(j)
            uv.append((u[j], v[j]))
    obs_kf, obs_pt, uv = np.array(obs_kf), np.array(obs_pt), np.array(uv)
    assert (np.bincount(obs_pt, minlength=n_pt) >= 2).all()  # each point in two views or more
    return T_cw, X, obs_kf, obs_pt, uv, rng


def _perturbed(T_cw, X, fixed, rng, rot=0.01, trans=0.05, point=0.1):
    T0 = T_cw.copy()
    for i in np.flatnonzero(~fixed).tolist():
        T0[i] = pose_from_rotvec(rng.normal(0, rot, 3), rng.normal(0, trans, 3)) @ T_cw[i]
    return T0, X + rng.normal(0, point, X.shape)


def _solve(T0, fixed, X0, obs_kf, obs_pt, uv, huber=2.45, iterations=20, first_pass=0,
           min_decrease=1e-3):
    sigma = np.ones(len(obs_kf))
    return ba.local_ba_problem(T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, huber, iterations,
                               first_pass, min_decrease)


def _with_gross_outliers(seed, share=0.05):
    """A window whose observations are ``share`` moved 30-80 px, and its perturbed start."""
    T_cw, X, obs_kf, obs_pt, uv, rng = _window(seed)
    fixed = np.zeros(len(T_cw), dtype=bool)
    fixed[:2] = True
    bad = rng.random(len(uv)) < share
    uv = uv.copy()
    ang = rng.uniform(0, 2 * np.pi, bad.sum())
    uv[bad] += rng.uniform(30, 80, bad.sum())[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    T0, X0 = _perturbed(T_cw, X, fixed, rng)
    return T_cw, fixed, T0, X0, obs_kf, obs_pt, uv


def _centre_error(poses, T_cw):
    return max(np.linalg.norm(camera_centre(poses[i]) - camera_centre(T_cw[i]))
               for i in range(len(T_cw)))


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n_kf=st.integers(3, 7))
def test_ba_recovers_the_free_poses_and_points_and_holds_the_fixed(seed, n_kf):
    T_cw, X, obs_kf, obs_pt, uv, rng = _window(seed, n_kf=n_kf)
    fixed = np.zeros(n_kf, dtype=bool)
    fixed[:2] = True  # two fixed keyframes fix the monocular gauge, scale included
    T0, X0 = _perturbed(T_cw, X, fixed, rng)
    poses, pts, e0, e1 = _solve(T0, fixed, X0, obs_kf, obs_pt, uv)
    assert e1 < 1e-6 * e0
    assert np.allclose(poses[fixed], T0[fixed], atol=1e-6)
    for i in range(n_kf):
        assert np.linalg.norm(camera_centre(poses[i]) - camera_centre(T_cw[i])) < 1e-4
    assert np.abs(pts - X).max() < 1e-3


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_ba_with_gross_outliers_beats_plain_least_squares(seed):
    """5 % of the observations moved 30-80 px: on any window the Huber cost leaves the camera
    centres nearer the truth than plain least squares on the same problem (over 501 random
    seeds: 0.06 of the plain error at the median, 0.70 at worst)."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
    robust, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv)
    plain, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv, huber=1e6)  # never reached
    assert _centre_error(robust, T_cw) < _centre_error(plain, T_cw)


def test_ba_with_gross_outliers_stays_near_the_truth():
    """The same on 40 fixed windows, as a distribution: the camera centres within 3 cm at the
    median and 6 cm for nine windows in ten, at under 0.15 of the plain error at the median.
    Over 501 random seeds: 1.6 cm median, 6.7 cm at the 99th percentile, 0.06 of the plain
    error at the median. Not a bound per window: the odd window has its Huber optimum far off
    (seed 798939: 0.37 m, however long it runs; seed 423859: 0.70 of the plain error), which
    is why this is not a property test with a bound on each draw (it was, and those seeds
    failed it)."""
    errors, ratios = [], []
    for seed in range(40):
        T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
        robust, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv)
        plain, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv, huber=1e6)
        errors.append(_centre_error(robust, T_cw))
        ratios.append(errors[-1] / _centre_error(plain, T_cw))
    assert np.median(errors) < 0.03
    assert np.percentile(errors, 90) < 0.06
    assert np.median(ratios) < 0.15


def test_a_second_round_without_the_outliers_beats_huber_alone():
    """ORB-SLAM's two rounds (``first_pass``): after 5 iterations the observations beyond
    chi2(2, 0.95) are left out of the other 5. On 10 windows with 5 % gross outliers the camera
    centres come out 0.2 cm off on average (0 on most), against 1.4 cm with one Huber round of
    the same 10 iterations (measured)."""
    one, two = [], []
    for seed in range(10):
        T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
        single, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv, iterations=10)
        rounds, _, _, _ = _solve(T0, fixed, X0, obs_kf, obs_pt, uv, iterations=10, first_pass=5)
        assert np.allclose(rounds[fixed], T0[fixed], atol=1e-6)
        one.append(_centre_error(single, T_cw))
        two.append(_centre_error(rounds, T_cw))
    assert max(two) < 0.02
    assert np.mean(two) < 0.4 * np.mean(one), (two, one)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_two_rounds_without_outliers_give_the_same_optimum(seed):
    """No outliers: the second round starts where the first stopped and ends on the optimum."""
    T_cw, X, obs_kf, obs_pt, uv, rng = _window(seed)
    fixed = np.zeros(len(T_cw), dtype=bool)
    fixed[:2] = True
    T0, X0 = _perturbed(T_cw, X, fixed, rng)
    poses, pts, e0, e1 = _solve(T0, fixed, X0, obs_kf, obs_pt, uv, first_pass=5)
    assert e1 < 1e-6 * e0
    assert _centre_error(poses, T_cw) < 1e-4
    assert np.abs(pts - X).max() < 1e-3


def _mixed_scales(obs_pt, rng):
    """Keypoint scales as the pyramid gives them: 1.2^level, levels 0-7."""
    return 1.2 ** rng.integers(0, 8, len(obs_pt)).astype(np.float64)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_points_first_elimination_reaches_gtsams_default_optimum(seed):
    """Eliminating every point before the poses, by sequential Cholesky, is only a faster way
    to the same optimum as GTSAM's default order (COLAMD, multifrontal): two rounds, gross
    outliers and mixed keypoint scales, the same poses and points to 1e-6."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
    sigma = _mixed_scales(obs_pt, np.random.default_rng(seed))
    args = (T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, 2.45, 10, 5)
    fast = ba.local_ba_problem(*args, points_first=True)
    default = ba.local_ba_problem(*args, points_first=False)
    assert np.abs(fast[0] - default[0]).max() < 1e-6
    assert np.abs(fast[1] - default[1]).max() < 1e-6
    assert abs(fast[3] - default[3]) < 1e-6 * default[2]


def test_the_initial_error_is_each_observations_huber_cost_at_its_own_scale():
    """The factor graph holds each observation with its own keypoint's scale and at its own
    keyframe and point: its initial error is the Huber cost of the residuals whitened by
    those scales, computed here without GTSAM (Huber k = 2.45 on the residual's norm)."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(7)
    sigma = _mixed_scales(obs_pt, np.random.default_rng(7))
    k = 2.45
    _, _, e0, _ = ba.local_ba_problem(T0, fixed, X0, obs_kf, obs_pt, uv, sigma, K4, k, 1)
    e2, _ = ba.reprojection_chi2(T0, X0, obs_kf, obs_pt, uv, sigma, K4)
    r = np.sqrt(e2)
    huber = np.where(r <= k, 0.5 * r ** 2, k * r - 0.5 * k * k)
    assert len(np.unique(sigma)) == 8
    assert abs(e0 - huber.sum()) < 1e-6 * huber.sum()


def _final_costs(seed, stops):
    """Final cost of one Huber round (20 iterations at most) on a noisy window with gross
    outliers, for each of ``stops`` (``min_decrease``)."""
    T_cw, fixed, T0, X0, obs_kf, obs_pt, uv = _with_gross_outliers(seed)
    uv = uv + np.random.default_rng(seed).normal(0.0, 1.0, uv.shape)
    return [_solve(T0, fixed, X0, obs_kf, obs_pt, uv, min_decrease=stop)[3] for stop in stops]


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_a_round_stops_once_an_iteration_gains_less_than_the_configured_share(seed):
    """``min_decrease`` only cuts Levenberg-Marquardt's path short: the looser the stop, the
    higher the final cost (0: run until the cost stops falling)."""
    final = _final_costs(seed, (0.0, 1e-3, 0.5))
    assert final[0] <= final[1] <= final[2]


def test_the_default_stop_ends_near_the_cost_of_running_on():
    """The default 1e-3 on 30 fixed noisy windows with gross outliers: the final cost within
    0.1 % of running on at the median and 1 % on every window. Over 301 random seeds: +0.02 %
    at the median, 0.33 % at the 99th percentile, 0.60 % at worst (seed 683116, which failed
    a bound of 0.2 % per draw)."""
    ratios = [b / a for a, b in (_final_costs(seed, (0.0, 1e-3)) for seed in range(30))]
    assert np.median(ratios) < 1.001
    assert max(ratios) < 1.01
