"""Two-view initialisation: the motion check's count of explained matches, the rule that the
chosen motion must explain a share of the model's inliers (a wrong fundamental matrix on a
KITTI copy had two thirds of its inliers behind a camera and set the map off by 7.9 m), and the
rule that the fundamental matrix's motion and the 5-point essential matrix's must agree."""

import cv2
import numpy as np
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.camera import PinholeCamera
from rescue_vslam.slam.features import Frame
from rescue_vslam.slam.geometry import skew, so3_exp
from rescue_vslam.slam.initialisation import (Initialiser, check_motion, five_point_motion,
                                             motions_agree)
from rescue_vslam.params.loader import load_params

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


def _forward_pair(rng, noise_px=0.3):
    """Matches of a camera moving forward 1 unit and turning 1 degree, with pixel noise."""
    R = so3_exp(np.array([0.0, np.radians(1.0), 0.0]))
    t = -R @ np.array([0.05, 0.0, 1.0])
    X = _scene(rng, 400)
    X[:, 2] += 4.0  # all points beyond the second camera's reach
    p1 = _project(np.eye(3), np.zeros(3), X) + rng.normal(0, noise_px, (400, 2))
    p2 = _project(R, t, X) + rng.normal(0, noise_px, (400, 2))
    return R, t / np.linalg.norm(t), p1, p2


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_the_five_point_motion_of_a_forward_pair_is_the_true_one(seed):
    R, t, p1, p2 = _forward_pair(np.random.default_rng(seed))
    inl, (R5, t5, check, _) = five_point_motion(CAM.K, p1, p2, 60)
    assert inl.sum() > 300
    # within the default agreement bounds (10 deg, 1 deg): the wrong 5-point motions seen on
    # KITTI copies were 75-99 deg off in translation and 4-10 deg in rotation
    p = load_params(None, {})
    assert motions_agree(R, t, R5, t5, p.init_agreement_translation_deg,
                         p.init_agreement_rotation_deg)


@given(axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       angle=st.floats(0.0, 170.0), turn=st.floats(0.0, 20.0))
def test_motions_agree_exactly_within_the_bounds(axis, angle, turn):
    a = np.array(axis)
    if np.linalg.norm(a) < 1e-3:
        a = np.array([0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    t = np.cross(a, [1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.cross(a, [0.0, 1.0, 0.0])
    t /= np.linalg.norm(t)  # perpendicular to the axis: turning it about the axis by `angle`
    t2 = so3_exp(a * np.radians(angle)) @ t
    R2 = so3_exp(a * np.radians(turn))
    assert motions_agree(np.eye(3), t, R2, t2, angle + 1e-6, turn + 1e-6)
    if angle > 1e-3:
        assert not motions_agree(np.eye(3), t, R2, t2, angle - 1e-3, 180.0)
    if turn > 1e-3:
        assert not motions_agree(np.eye(3), t, R2, t2, 180.0, turn - 1e-3)


def test_a_start_is_refused_when_the_fundamental_matrix_motion_disagrees_with_the_5_point_one(
        monkeypatch):
    import rescue_vslam.slam.initialisation as initialisation
    R, t, p1, p2 = _forward_pair(np.random.default_rng(3))
    params = load_params(None, {"init_min_parallax_deg": 0.0})
    res, why = Initialiser(CAM, params)._reconstruct(p1, p2)
    assert res is not None and why == ""
    assert motions_agree(R, t, res[0], res[1], 10.0, 1.0)
    # a 5-point estimate that explains the same matches with a motion 30 degrees off
    real = initialisation.five_point_motion

    def five_point_30_deg_off(K, q1, q2, min_points):
        inl, (R5, t5, check, second) = real(K, q1, q2, min_points)
        return inl, (R5, so3_exp(np.array([0.0, np.radians(30.0), 0.0])) @ t5, check, second)

    monkeypatch.setattr(initialisation, "five_point_motion", five_point_30_deg_off)
    res, why = Initialiser(CAM, params)._reconstruct(p1, p2)
    assert res is None and why == "fundamental and 5-point essential motions disagree"
    # the agreement rule is what refuses it
    lax = load_params(None, {"init_min_parallax_deg": 0.0, "init_agreement_translation_deg": 40.0})
    assert Initialiser(CAM, lax)._reconstruct(p1, p2)[0] is not None


def _two_frames_after(rng, n=400):
    """A reference and two frames of a forward walk (the true motion is the same to the
    2nd and 3rd frame up to pixel noise), their matches through identical descriptors."""
    R, t, p1, p2 = _forward_pair(rng)
    desc = rng.integers(0, 256, (len(p1), 32), dtype=np.uint8)
    frames = [_frame_of(0, p1, desc), _frame_of(1, p2, desc),
              _frame_of(2, p2 + rng.normal(0, 0.2, p2.shape), desc)]
    return R, t, frames


def _motion_patch(monkeypatch, fundamental_turn_deg, five_turn_deg):
    """The fundamental matrix's motion and the 5-point one each with its translation turned
    about the vertical by the angle given for that call (a list, one angle per frame)."""
    import rescue_vslam.slam.initialisation as initialisation
    real_best, real_five = initialisation._best_motion, initialisation.five_point_motion
    calls = {"f": 0, "5": 0}

    def turned(t, deg):
        return so3_exp(np.array([0.0, np.radians(deg), 0.0])) @ np.ravel(t)

    def best(hyps, K, q1, q2):
        R, t, check, second = real_best(hyps, K, q1, q2)
        deg = fundamental_turn_deg[min(calls["f"], len(fundamental_turn_deg) - 1)]
        calls["f"] += 1
        return R, turned(t, deg), check, second

    def five(K, q1, q2, min_points):
        monkeypatch.setattr(initialisation, "_best_motion", real_best)
        try:
            inl, (R5, t5, check, second) = real_five(K, q1, q2, min_points)
        finally:
            monkeypatch.setattr(initialisation, "_best_motion", best)
        deg = five_turn_deg[min(calls["5"], len(five_turn_deg) - 1)]
        calls["5"] += 1
        return inl, (R5, turned(t5, deg), check, second)

    monkeypatch.setattr(initialisation, "_best_motion", best)
    monkeypatch.setattr(initialisation, "five_point_motion", five)


def test_a_five_point_motion_that_holds_while_the_fundamental_one_jumps_starts_the_map(
        monkeypatch):
    """A forward walk whose fundamental matrix comes out 70 deg off one way, then the other
    (as on a rescue scenario's first metres) while the 5-point motion stays true: the first
    disagreement waits, the second frame starts on the 5-point motion; with the key off, both
    wait."""
    R, t, frames = _two_frames_after(np.random.default_rng(11))
    params = load_params(None, {"init_min_parallax_deg": 0.0})
    _motion_patch(monkeypatch, [70.0, -70.0], [0.0])
    init = Initialiser(CAM, params)
    assert init.try_initialise(frames[0]) is None
    assert init.try_initialise(frames[1]) is None
    res = init.try_initialise(frames[2])
    assert res is not None
    R_got, t_got = res.T_cw[:3, :3], res.T_cw[:3, 3] / np.linalg.norm(res.T_cw[:3, 3])
    assert motions_agree(R, t, R_got, t_got, 10.0, 1.0)

    monkeypatch.undo()
    _motion_patch(monkeypatch, [70.0, -70.0], [0.0])
    off = Initialiser(CAM, load_params(None, {"init_min_parallax_deg": 0.0,
                                              "init_consecutive_five_point": False}))
    assert [off.try_initialise(f) for f in frames] == [None, None, None]


def test_a_disagreement_where_both_motions_hold_still_waits(monkeypatch):
    """The 5-point motion 50 deg off on both frames and the fundamental matrix's true on
    both: each estimate holds, neither is preferred, the start waits."""
    _, _, frames = _two_frames_after(np.random.default_rng(12))
    _motion_patch(monkeypatch, [0.0], [50.0])
    init = Initialiser(CAM, load_params(None, {"init_min_parallax_deg": 0.0}))
    assert [init.try_initialise(f) for f in frames] == [None, None, None]
    assert init.reference is frames[0]
