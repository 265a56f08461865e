"""Shared fixtures: synthetic sequences rendered once per session, the KITTI data if present."""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import synthetic  # noqa: E402

KITTI = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                      "kitti06_0000_0050"))
BLANK = tuple(range(26, 32))


@pytest.fixture(scope="session")
def straight_seq():
    return synthetic.make_sequence(synthetic.straight_poses(50), seed=0)


@pytest.fixture(scope="session")
def blackout_seq():
    return synthetic.make_sequence(synthetic.straight_poses(56), seed=1, blank=BLANK)


@pytest.fixture(scope="session")
def loop_seq():
    return synthetic.make_sequence(synthetic.loop_poses(110, overlap=0.15), seed=2)


@pytest.fixture(scope="session")
def synthetic_camera():
    from rescue_vslam.slam import PinholeCamera
    return PinholeCamera(synthetic.FX, synthetic.FY, synthetic.CX, synthetic.CY,
                         synthetic.WIDTH, synthetic.HEIGHT)


def run_system(seq, camera, **overrides):
    """Run the SLAM system synchronously over a synthetic sequence."""
    from rescue_vslam.slam import SlamSystem, load_params
    values = {"threaded": False}
    values.update(overrides)
    system = SlamSystem(camera, load_params(overrides=values))
    try:
        for i, img in enumerate(seq.images):
            system.process(img, i / 10.0)
        system.finish()
    finally:
        system.close()
    return system


def trajectory_ate(system, gt_poses):
    from rescue_vslam.slam.evaluation import ate
    traj = system.trajectory()
    idx = [i for i, _, _ in traj]
    est = np.array([T[:3, 3] for _, _, T in traj])
    return ate(est, gt_poses[idx, :3, 3]), idx
