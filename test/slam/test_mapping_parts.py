"""Parts added for speed and accuracy: the epipolar-guided triangulation search, the
Gauss-Newton pose refinement, the background local BA, prefetched features, one BLAS thread."""

import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.slam.bundle_adjustment import optimise_pose
from rescue_vslam.slam.geometry import skew
from rescue_vslam.slam.background_ba import BackgroundBa
from rescue_vslam.slam.local_mapping import search_for_triangulation
from rescue_vslam.app.slam_mode import prefetched_frames
from rescue_vslam.slam.timing import limit_blas_threads
from slam_helpers import pose_from_rotvec

K4 = (500.0, 500.0, 320.0, 240.0)
K = np.array([[K4[0], 0, K4[2]], [0, K4[1], K4[3]], [0, 0, 1.0]])


def _project(T, X):
    Pc = X @ T[:3, :3].T + T[:3, 3]
    return np.c_[K4[0] * Pc[:, 0] / Pc[:, 2] + K4[2], K4[1] * Pc[:, 1] / Pc[:, 2] + K4[3]], Pc[:, 2]


def _view(uv, desc, octave=None):
    octave = np.zeros(len(uv), dtype=np.int64) if octave is None else octave
    return SimpleNamespace(uv=uv, desc=desc, octave=octave, sigma=1.2 ** octave)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), tx_cm=st.integers(20, 100), tz_cm=st.integers(-50, 50))
def test_triangulation_search_finds_true_pairs_on_epipolar_lines(seed, tx_cm, tz_cm):
    rng = np.random.default_rng(seed)
    tx, tz = tx_cm / 100.0, tz_cm / 100.0
    n = 150
    X = np.c_[rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(4, 12, n)]
    T1 = np.eye(4)
    T2 = pose_from_rotvec([0.0, rng.uniform(-0.05, 0.05), 0.0], [-tx, 0.0, tz])
    uv1, _ = _project(T1, X)
    uv2, z2 = _project(T2, X)
    desc = rng.integers(0, 256, (n, 32), dtype=np.uint8)
    noisy = desc.copy()
    flips = rng.integers(0, 32, (n, 2))
    noisy[np.arange(n)[:, None], flips] ^= np.uint8(1)  # a few bits differ between the views
    # distractors in view 2: other descriptors scattered over the image
    m = 100
    uv2_all = np.r_[uv2 + rng.normal(0, 0.3, uv2.shape), rng.uniform([0, 0], [640, 480], (m, 2))]
    desc2_all = np.r_[noisy, rng.integers(0, 256, (m, 32), dtype=np.uint8)]
    perm = rng.permutation(n + m)
    v1 = _view(uv1, desc)
    v2 = _view(uv2_all[perm], desc2_all[perm])
    R21 = T2[:3, :3] @ T1[:3, :3].T
    t21 = T2[:3, 3] - R21 @ T1[:3, 3]
    Kinv = np.linalg.inv(K)
    F = Kinv.T @ skew(t21) @ R21 @ Kinv
    i1, i2 = search_for_triangulation(v1, v2, np.arange(n), np.arange(n + m), F, 50, 0.6)
    # one to one
    assert len(np.unique(i1)) == len(i1) and len(np.unique(i2)) == len(i2)
    # every pair lies in the epipolar band of its second keypoint
    x1 = np.c_[v1.uv[i1], np.ones(len(i1))]
    x2 = np.c_[v2.uv[i2], np.ones(len(i2))]
    lines = x1 @ F.T
    d = np.abs(np.sum(lines * x2, axis=1)) / np.hypot(lines[:, 0], lines[:, 1])
    assert np.all(d < np.sqrt(3.84) * v2.sigma[i2] + 1e-9)
    # the true pairs are found and nothing else
    true_of = np.argsort(perm)[:n]  # index in view 2 of point k
    assert np.mean(true_of[i1] == i2) > 0.97
    assert len(i1) >= 0.9 * np.count_nonzero(z2 > 0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), outlier_pct=st.integers(0, 30))
def test_pose_refinement_recovers_pose_and_flags_outliers(seed, outlier_pct):
    rng = np.random.default_rng(seed)
    outliers = outlier_pct / 100.0
    n = 200
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(3, 20, n)]
    T_true = pose_from_rotvec(rng.normal(0, 0.05, 3), rng.normal(0, 0.2, 3))
    uv, _ = _project(T_true, X)
    uv = uv + rng.normal(0, 0.5, uv.shape)
    bad = rng.random(n) < outliers
    uv[bad] += rng.uniform(15, 60, (int(bad.sum()), 2)) * rng.choice([-1, 1], (int(bad.sum()), 2))
    T0 = pose_from_rotvec(rng.normal(0, 0.01, 3), rng.normal(0, 0.05, 3)) @ T_true
    T, inl = optimise_pose(T0, X, uv, np.ones(n), K4)
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.02
    assert np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ T_true[:3, :3]) - 1) / 2, -1, 1))) < 0.1
    assert not np.any(inl & bad)
    assert np.mean(inl[~bad]) > 0.9


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10 ** 6), scale_err=st.floats(-0.05, 0.05))
def test_pose_refinement_returns_a_rotation_even_from_a_scaled_one(seed, scale_err):
    """A start pose whose rotation block is off SO(3) (scaled by 1 + e, as chained poses drift)
    comes back as a rigid motion: R R^T = I, det R = 1, the camera centre where it truly is."""
    rng = np.random.default_rng(seed)
    n = 150
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(3, 20, n)]
    T_true = pose_from_rotvec(rng.normal(0, 0.05, 3), rng.normal(0, 0.2, 3))
    uv, _ = _project(T_true, X)
    T0 = T_true.copy()
    T0[:3, :3] *= 1.0 + scale_err
    T, _ = optimise_pose(T0, X, uv, np.ones(n), K4)
    R = T[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0, atol=1e-12)
    centre = -R.T @ T[:3, 3]
    assert np.linalg.norm(centre - (-T_true[:3, :3].T @ T_true[:3, 3])) < 1e-6


def test_background_ba_solves_while_the_caller_goes_on_and_applies_when_collected():
    release = threading.Event()
    started = threading.Event()

    def solve(job):
        started.set()
        release.wait(5)
        return ("result of", job)

    bg = BackgroundBa()
    try:
        assert bg.idle() and bg.collect() is None
        bg.submit("job 1", solve, due_frame=12)
        assert started.wait(5)
        assert not bg.idle()
        assert not bg.due(11) and bg.due(12) and bg.due(13)
        with pytest.raises(RuntimeError):
            bg.submit("job 2", solve)  # one at a time: the previous one must be applied first
        release.set()
        assert bg.collect() == ("job 1", ("result of", "job 1"))
        assert bg.idle() and not bg.due(100) and bg.collect() is None
    finally:
        bg.close()


def test_background_ba_error_is_dropped_not_raised():
    """A failed BA job costs its keyframe that round's optimisation, not the map: collect()
    gives nothing for it (test_background_ba.py checks it is reported once and the next jobs
    are applied)."""
    def solve(job):
        raise ValueError("optimiser failed")

    bg = BackgroundBa()
    try:
        bg.submit("job", solve)
        assert bg.collect() is None
    finally:
        bg.close()


def test_prefetched_frames_keep_order_and_extract_in_another_thread():
    seen = []

    class FakeSystem:
        def extract(self, image, timestamp):
            seen.append((threading.current_thread().name, timestamp))
            return SimpleNamespace(value=int(image[0, 0]), timestamp=timestamp)

    images = ((i, np.full((2, 2), i, dtype=np.uint8)) for i in range(7))
    frames = list(prefetched_frames(FakeSystem(), images, fps=10.0))
    assert [f.value for f in frames] == list(range(7))
    assert [round(f.timestamp, 6) for f in frames] == [round(i / 10.0, 6) for i in range(7)]
    assert all(name != threading.main_thread().name for name, _ in seen)


def test_prefetched_runs_up_to_depth_items_ahead_in_order_and_stops_early():
    """With depth 3 the worker gets up to three items ahead of the caller, never more, the
    results come in order, and a caller that stops early stops the work."""
    from rescue_vslam.app.slam_mode import prefetched
    done = []
    def work(i):
        done.append(i)
        return i * 10

    results = prefetched(iter(range(20)), work, depth=3)
    assert next(results) == 0
    deadline = time.time() + 5.0
    while len(done) < 4 and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(0.1)
    assert done == [0, 1, 2, 3]      # item 0 taken, 1-3 ahead, 4 not started
    assert [next(results) for _ in range(4)] == [10, 20, 30, 40]
    results.close()
    n = len(done)
    time.sleep(0.1)
    assert len(done) == n <= 8       # no more than was queued, and nothing after the stop


def test_blas_limited_when_openblas_is_loaded():
    with open("/proc/self/maps") as f:
        has_openblas = any("openblas" in line.lower() for line in f)
    told = limit_blas_threads(1)
    assert told >= (1 if has_openblas else 0)
    a = np.random.default_rng(0).normal(size=(6, 6)) + 6 * np.eye(6)
    assert np.allclose(a @ np.linalg.solve(a, np.ones(6)), 1.0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10 ** 6))
def test_pose_refit_ignores_points_seen_by_two_keyframes(seed):
    """Points seen by 2 keyframes carry a (here simulated) depth error; with enough points seen
    by 3 or more, the refit follows those and lands nearer the true pose."""
    from rescue_vslam.params.loader import load_params
    from rescue_vslam.slam.timing import StageTimers
    from rescue_vslam.slam.tracking import Tracker
    rng = np.random.default_rng(seed)
    n = 240
    X = np.c_[rng.uniform(-4, 4, n), rng.uniform(-3, 3, n), rng.uniform(4, 20, n)]
    T_true = pose_from_rotvec(rng.normal(0, 0.02, 3), [0.0, 0.0, 1.0])
    uv, _ = _project(T_true, X)
    fresh = np.arange(n) < n // 3
    X_map = X.copy()
    X_map[fresh] *= 0.93  # two-view points placed 7 % too close (a baseline error)
    mp = SimpleNamespace(pos=X_map, obs=[{0: 0, 1: 0} if f else {0: 0, 1: 0, 2: 0}
                                         for f in fresh])
    camera = SimpleNamespace(fx=K4[0], fy=K4[1], cx=K4[2], cy=K4[3], K=K)
    tracker = Tracker(camera, mp, load_params(overrides={"threaded": False}), StageTimers())
    frame = SimpleNamespace(uv=uv, sigma=np.ones(n))
    pids = kidx = np.arange(n)
    T_all, _ = optimise_pose(np.eye(4) @ T_true, X_map, uv, np.ones(n), K4)
    T_refit = tracker._refit_to_seasoned(frame, T_all, pids, kidx)
    err = lambda T: np.linalg.norm(T[:3, 3] - T_true[:3, 3])  # noqa: E731
    assert err(T_refit) < 0.2 * err(T_all) + 1e-4
    # too few seasoned points: the pose is kept as it is
    mp.obs = [{0: 0, 1: 0}] * (n - 10) + [{0: 0, 1: 0, 2: 0}] * 10
    assert tracker._refit_to_seasoned(frame, T_all, pids, kidx) is T_all


def test_a_started_ba_worker_given_to_the_system_is_used_and_closed_with_it(monkeypatch):
    """slam_node starts the BA worker before images come and hands it to the system."""
    import rescue_vslam.slam.background_ba as background_ba
    from rescue_vslam.slam import SlamSystem, load_params
    from rescue_vslam.slam.background_ba import BaWorker
    from rescue_vslam.slam.camera import PinholeCamera
    cam = PinholeCamera(500.0, 500.0, 320.0, 240.0, 640, 480)
    worker = BaWorker()

    def no_second_worker():
        raise AssertionError("the system started a worker of its own")

    monkeypatch.setattr(background_ba, "BaWorker", no_second_worker)
    system = SlamSystem(cam, load_params(overrides={"threaded": True}), ba_worker=worker)
    worker.call("ping")  # raises if the worker is gone
    assert worker.proc.poll() is None
    system.close()
    assert worker.proc.wait(timeout=10) == 0
    unused = BaWorker()
    SlamSystem(cam, load_params(overrides={"threaded": False}), ba_worker=unused).close()
    assert unused.proc.wait(timeout=10) == 0  # not needed without threads: closed at once


def test_every_bundle_adjustment_gets_the_configured_stop(straight_seq, synthetic_camera,
                                                          monkeypatch):
    """``ba_min_relative_decrease`` from the config reaches every BA of a run: at the start,
    each local BA and the final one."""
    import rescue_vslam.slam.local_mapping as mapping_module
    import rescue_vslam.slam.system as system_module
    from slam_helpers import run_system
    seen = []

    def spy(real):
        def call(*args):
            seen.append(args[11])
            return real(*args)
        return call

    monkeypatch.setattr(mapping_module, "local_ba_problem", spy(mapping_module.local_ba_problem))
    monkeypatch.setattr(system_module, "local_ba_problem", spy(system_module.local_ba_problem))
    system = run_system(straight_seq, synthetic_camera, ba_min_relative_decrease=0.0037)
    assert len(seen) >= 5 and system.status().init_frame is not None
    assert set(seen) == {0.0037}
