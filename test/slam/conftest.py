"""Shared fixtures: synthetic sequences rendered once per session, the KITTI data if present."""

import pytest

import synthetic
from slam_helpers import BLANK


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
