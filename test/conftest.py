"""Shared fixtures for the library tests (plain pytest; the rostests live in test/ros/)."""

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from lib_helpers import ROOT, SHARED, SRC  # noqa: E402

if SRC not in sys.path:
    sys.path.insert(0, SRC)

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
    from rescue_vslam.detection import Detector
    return Detector(min_conf=0.25, classes=[0])


@pytest.fixture(scope="session")
def config():
    from rescue_vslam.config import load_config
    return load_config()
