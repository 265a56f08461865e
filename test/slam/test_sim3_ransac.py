"""The loop's Sim(3) RANSAC, all hypotheses at once: the same similarity and inliers as one
hypothesis at a time (the reference below, written out with the scalar Umeyama), over random
scenes with outliers and noise; a scene of repeated points (samples with no spread); and the
batch Umeyama against the scalar one on each set."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.bundle_adjustment import sim3_matrix, sim3_parts
from rescue_vslam.slam.geometry import inv_T, project, so3_exp, umeyama
from rescue_vslam.slam.loop_closure import CHI2_LOOP, inv_sim3, sim3_ransac, umeyama_batch

K4 = (500.0, 500.0, 319.5, 239.5)


def reference_sim3_ransac(P_cur, P_loop, kf, idx_cur, cand, idx_loop, K4, rng, iterations=300):
    """One hypothesis at a time, as the loop closer did before the batch version."""
    n = len(P_cur)
    best_inl = np.zeros(n, dtype=bool)
    if n < 3:
        return None, best_inl
    s_cur = kf.sigma[idx_cur] ** 2
    s_loop = cand.sigma[idx_loop] ** 2

    def inliers(S):
        s, R, t = sim3_parts(S)
        uv1, z1 = project(s * (P_cur @ R.T) + t, K4, cand.T_cw)
        si, Ri, ti = sim3_parts(inv_sim3(S))
        uv2, z2 = project(si * (P_loop @ Ri.T) + ti, K4, kf.T_cw)
        e1 = np.sum((uv1 - cand.uv[idx_loop]) ** 2, axis=1) / s_loop
        e2 = np.sum((uv2 - kf.uv[idx_cur]) ** 2, axis=1) / s_cur
        return (e1 < CHI2_LOOP) & (e2 < CHI2_LOOP) & (z1 > 0) & (z2 > 0)

    for _ in range(iterations):
        sample = rng.choice(n, 3, replace=False)
        try:
            s, R, t = umeyama(P_cur[sample], P_loop[sample], with_scale=True)
        except (ValueError, np.linalg.LinAlgError):
            continue
        if not np.isfinite(s) or s <= 0:
            continue
        inl = inliers(sim3_matrix(s, R, t))
        if inl.sum() > best_inl.sum():
            best_inl = inl
    if best_inl.sum() < 3:
        return None, best_inl
    s, R, t = umeyama(P_cur[best_inl], P_loop[best_inl], with_scale=True)
    S = sim3_matrix(s, R, t)
    return S, inliers(S)


def _pose_cw(yaw_deg: float, centre) -> np.ndarray:
    T_wc = np.eye(4)
    T_wc[:3, :3] = so3_exp(np.array([0.0, math.radians(yaw_deg), 0.0]))
    T_wc[:3, 3] = centre
    return inv_T(T_wc)


def _scene(seed: int, n: int, outliers: float, noise_px: float, duplicates: int):
    """Points in front of two keyframes, the loop side's the current side's under a known
    similarity; a share of the matches wrong, pixel noise, some points repeated (samples
    with two equal points: no spread to fit)."""
    rng = np.random.default_rng(seed)
    X = rng.uniform([-3, -2, 4], [3, 2, 12], size=(n, 3))
    if duplicates:
        X[:duplicates] = X[0]
    S_true = sim3_matrix(float(rng.uniform(0.7, 1.4)),
                         so3_exp(rng.normal(0, 0.2, 3)), rng.normal(0, 0.5, 3))
    P_cur = X
    P_loop = X @ S_true[:3, :3].T + S_true[:3, 3]
    wrong = rng.random(n) < outliers
    P_loop[wrong] = rng.uniform([-3, -2, 4], [3, 2, 12], size=(int(wrong.sum()), 3))
    T_kf = _pose_cw(0.0, [0.0, 0.0, 0.0])
    T_cand = _pose_cw(float(rng.uniform(-10, 10)), rng.normal(0, 0.3, 3))
    uv_kf, _ = project(P_cur, K4, T_kf)
    uv_cand, _ = project(P_loop, K4, T_cand)
    uv_kf += rng.normal(0, noise_px, uv_kf.shape)
    uv_cand += rng.normal(0, noise_px, uv_cand.shape)
    octave = rng.integers(0, 4, n)
    kf = SimpleNamespace(T_cw=T_kf, uv=uv_kf, sigma=1.2 ** octave)
    cand = SimpleNamespace(T_cw=T_cand, uv=uv_cand, sigma=1.2 ** octave[::-1].copy())
    return P_cur, P_loop, kf, cand


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), n=st.integers(3, 400), outliers=st.floats(0.0, 0.9),
       noise=st.floats(0.0, 3.0), iterations=st.integers(1, 300))
def test_the_batch_ransac_is_the_one_hypothesis_at_a_time_ransac(seed, n, outliers, noise,
                                                                  iterations):
    P_cur, P_loop, kf, cand = _scene(seed, n, outliers, noise, 0)
    idx = np.arange(n)
    S_ref, inl_ref = reference_sim3_ransac(P_cur, P_loop, kf, idx, cand, idx, K4,
                                           np.random.default_rng(seed), iterations)
    S, inl = sim3_ransac(P_cur, P_loop, kf, idx, cand, idx, K4,
                         np.random.default_rng(seed), iterations)
    assert (S is None) == (S_ref is None)
    if S is not None:
        np.testing.assert_allclose(S, S_ref, rtol=1e-9, atol=1e-9)
    # a point exactly on the chi2 bound may fall either way in the last bit: allow one
    assert np.count_nonzero(inl != inl_ref) <= 1


@pytest.mark.parametrize("duplicates", [0, 40])
def test_the_ransac_finds_the_similarity_among_outliers(duplicates):
    # (40 copies of one point: many samples with no spread, which fit nothing)
    P_cur, P_loop, kf, cand = _scene(3, 300, 0.5, 0.5, duplicates)
    idx = np.arange(300)
    S, inl = sim3_ransac(P_cur, P_loop, kf, idx, cand, idx, K4, np.random.default_rng(0))
    assert S is not None
    good = np.linalg.norm(P_cur @ S[:3, :3].T + S[:3, 3] - P_loop, axis=1) < 0.05
    assert inl.sum() >= 0.9 * good.sum() and good.sum() > 100
    assert np.count_nonzero(inl & ~good) <= 3  # a wrong match may land near by chance


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10 ** 6), k=st.integers(1, 20), n=st.integers(3, 30))
def test_the_batch_umeyama_is_the_scalar_one_on_each_set(seed, k, n):
    rng = np.random.default_rng(seed)
    src = rng.normal(0, 1, (k, n, 3))
    dst = rng.normal(0, 1, (k, n, 3))
    s, R, t = umeyama_batch(src, dst)
    for j in range(k):
        s1, R1, t1 = umeyama(src[j], dst[j], with_scale=True)
        np.testing.assert_allclose(s[j], s1, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(R[j], R1, atol=1e-9)
        np.testing.assert_allclose(t[j], t1, atol=1e-9)


def test_a_sample_with_no_spread_gets_scale_one():
    src = np.zeros((2, 3, 3))
    src[1] = np.eye(3)
    s, R, t = umeyama_batch(src, np.ones((2, 3, 3)))
    assert s[0] == 1.0 and np.all(np.isfinite(R)) and np.all(np.isfinite(t))


def test_an_svd_that_does_not_converge_falls_back_to_one_sample_at_a_time(monkeypatch):
    from rescue_vslam.slam import loop_closure
    P_cur, P_loop, kf, cand = _scene(5, 200, 0.4, 0.5, 0)
    idx = np.arange(200)
    S, inl = sim3_ransac(P_cur, P_loop, kf, idx, cand, idx, K4, np.random.default_rng(1))

    def fails(src, dst):
        raise np.linalg.LinAlgError("SVD did not converge")

    monkeypatch.setattr(loop_closure, "umeyama_batch", fails)
    S2, inl2 = sim3_ransac(P_cur, P_loop, kf, idx, cand, idx, K4, np.random.default_rng(1))
    assert S is not None and S2 is not None
    np.testing.assert_allclose(S2, S, rtol=1e-9, atol=1e-9)
    assert np.count_nonzero(inl != inl2) <= 1
