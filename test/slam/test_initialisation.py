"""Two-view initialisation: the motion check's count of explained matches, and the rule that
the chosen motion must explain a share of the model's inliers (a wrong fundamental matrix on a
KITTI copy had two thirds of its inliers behind a camera and set the map off by 7.9 m)."""

import cv2
import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import skew, so3_exp
from rescue_vslam.slam.initialisation import Initialiser, check_motion
from rescue_vslam.slam.params import load_params

CAM = PinholeCamera(500.0, 500.0, 320.0, 240.0, 640, 480)


def _project(R, t, X):
    Pc = X @ R.T + t
    return (Pc[:, :2] / Pc[:, 2:3]) * [CAM.fx, CAM.fy] + [CAM.cx, CAM.cy]


# the second camera 1 unit to the side of the first, turned 3 degrees
R_TRUE = so3_exp(np.array([0.0, 0.05, 0.0]))
T_TRUE = -R_TRUE @ np.array([1.0, 0.0, 0.2])
T_TRUE /= np.linalg.norm(T_TRUE)


def _scene(rng, n):
    """Points in front of the first camera, seen by the second one too."""
    return np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(4, 12, n)]


def _ghosts(R, t, n, rng):
    """``n`` match pairs that fit the essential matrix of (R, t) exactly but come from the other
    three motions it also admits (-t, and the twisted pair): points in front of both cameras
    for one of those, none for the true motion."""
    E = skew(t) @ R
    R1, R2, tt = cv2.decomposeEssentialMat(E)
    tt = tt.ravel()
    others = [(Ra, ta) for Ra in (R1, R2) for ta in (tt, -tt)
              if not (np.allclose(Ra, R, atol=1e-6) and np.allclose(ta, t, atol=1e-6))]
    p1, p2 = [], []
    for k in range(n):
        Ra, ta = others[k % 3]
        for _ in range(100000):  # the twisted pair sees in front of both only near the baseline
            Y = np.array([rng.uniform(-4, 4), rng.uniform(-3, 3), rng.uniform(0.05, 12)])
            if (Ra @ Y + ta)[2] > 0.05:
                break
        p1.append(_project(np.eye(3), np.zeros(3), Y[None])[0])
        p2.append(_project(Ra, ta, Y[None])[0])
    return np.array(p1), np.array(p2)


@settings(max_examples=40, deadline=None)
@given(w=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
       d=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       seed=st.integers(0, 10 ** 6))
def test_the_true_motion_explains_every_match_and_its_mirror_only_the_far_ones(w, d, seed):
    d = np.asarray(d) + [0.0, 0.0, 1e-3]
    R = so3_exp(np.asarray(w))
    t = d / np.linalg.norm(d)
    rng = np.random.default_rng(seed)
    X = np.c_[rng.uniform(-3, 3, 80), rng.uniform(-3, 3, 80), rng.uniform(3, 30, 80)]
    X = X[(X @ R.T + t)[:, 2] > 0.5]
    p1, p2 = _project(np.eye(3), np.zeros(3), X), _project(R, t, X)
    true = check_motion(R, t, CAM.K, p1, p2)
    assert true.n_consistent == len(X)
    # the opposite translation puts the points behind a camera: only those with too little
    # parallax to place them (here: under 1 degree in the true geometry) may still count
    wrong = check_motion(R, -t, CAM.K, p1, p2)
    c2 = -R.T @ t
    a, b = X, X - c2
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    tiny = np.degrees(np.arccos(np.clip(cos, -1, 1))) < 1.0
    assert wrong.n_consistent <= np.count_nonzero(tiny)


def test_ghost_matches_fit_the_model_but_not_its_motion():
    R, t = R_TRUE, T_TRUE
    g1, g2 = _ghosts(R, t, 90, np.random.default_rng(0))
    F = np.linalg.inv(CAM.K).T @ skew(t) @ R @ np.linalg.inv(CAM.K)
    residual = np.abs(np.sum((np.c_[g2, np.ones(90)] @ F) * np.c_[g1, np.ones(90)], axis=1))
    assert residual.max() < 1e-6
    assert check_motion(R, t, CAM.K, g1, g2).n_consistent <= 3


def _reconstruct(ghost_share, min_consistent):
    rng = np.random.default_rng(1)
    n_ghost = int(round(300 * ghost_share))
    X = _scene(rng, 300 - n_ghost)
    g1, g2 = _ghosts(R_TRUE, T_TRUE, n_ghost, rng)
    p1 = np.r_[_project(np.eye(3), np.zeros(3), X), g1]
    p2 = np.r_[_project(R_TRUE, T_TRUE, X), g2]
    params = load_params(None, {"init_min_consistent": min_consistent})
    return Initialiser(CAM, params)._reconstruct(p1, p2)[0]


def test_a_motion_that_explains_most_inliers_is_accepted():
    res = _reconstruct(0.3, 0.5)
    assert res is not None
    R, t = res[0], res[1]
    assert np.degrees(np.arccos(np.clip(t @ T_TRUE, -1, 1))) < 2.0
    assert np.allclose(R, R_TRUE, atol=1e-2)


def test_a_motion_that_explains_a_minority_of_inliers_is_refused():
    assert _reconstruct(0.6, 0.5) is None
    # the share rule is what refuses it: without the rule the same matches initialise
    assert _reconstruct(0.6, 0.0) is not None


def _frame_of(index, uv, desc):
    return Frame(index, 0.1 * index, uv, np.zeros(len(uv), dtype=np.int64), desc, 1.2,
                 (CAM.width, CAM.height))


def test_the_reference_is_replaced_once_no_model_fits_its_matches_and_kept_while_one_does():
    rng = np.random.default_rng(5)
    X = _scene(rng, 300)
    desc = rng.integers(0, 256, (300, 32), dtype=np.uint8)
    init = Initialiser(CAM, load_params(None, {}))
    ref = _frame_of(0, _project(np.eye(3), np.zeros(3), X), desc)
    assert init.try_initialise(ref) is None and init.reference is ref
    # a small true motion: the model fits, the parallax is too small; wait for more
    R, t = so3_exp(np.array([0.0, 0.002, 0.0])), np.array([-0.01, 0.0, 0.0])
    near = _frame_of(1, _project(R, t, X), desc)
    assert init.try_initialise(near) is None and init.reference is ref
    # the same descriptors at unrelated places: no two-view model, so the reference is stale
    scrambled = _frame_of(2, _project(R, t, X)[rng.permutation(300)], desc)
    assert init.try_initialise(scrambled) is None and init.reference is scrambled
