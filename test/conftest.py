"""Shared fixtures for the library tests (plain pytest; the rostests live in test/ros/)."""

import os

import pytest

from lib_helpers import ROOT, SHARED

collect_ignore = ["ros"]


def default_video() -> str:
    for path in (os.environ.get("RESCUE_VSLAM_VIDEO", ""),
                 os.path.join(ROOT, ".cache", "data", "vtest.avi"),
                 os.path.join(SHARED, "data", "vtest.avi")):
        if path and os.path.isfile(path):
            return path
    pytest.skip("no vtest.avi (./rescue setup provides it)")


@pytest.fixture(scope="session")
def vtest_path() -> str:
    return default_video()


@pytest.fixture(scope="session")
def assets_dir() -> str:
    from ultralytics.utils import ASSETS
    return str(ASSETS)


@pytest.fixture(scope="session")
def detector():
    from rescue_vslam.detection.detector import Detector
    return Detector(min_conf=0.25, classes=[0])


@pytest.fixture(scope="session")
def config():
    from rescue_vslam.params.loader import load_config
    return load_config()
