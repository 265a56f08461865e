"""The default demo input that ``./rescue setup`` makes (DESIGN §6): the rescue scenario in
``.cache/scenario/``, whole and loadable, with people standing and walking and a moving camera,
and the files ``./rescue demo`` hands demo.launch (images, camera_info.yaml, calib.txt, fps,
camera_height_m)."""

import glob
import os
import re

import cv2
import numpy as np
import pytest

from lib_helpers import ROOT
from rescue_vslam.scenario import load
from rescue_vslam.slam.camera import load_calibration

SCENARIO = os.path.join(ROOT, ".cache", "scenario")
SEED = 0   # the rescue script's SCENARIO_SEED


@pytest.fixture(scope="module")
def scenario(vtest_path):
    """The setup's scenario (skipped, as setup skips it, where there is no default video)."""
    assert os.path.isfile(os.path.join(SCENARIO, "scenario.json")), \
        "no scenario in %s: ./rescue setup makes it" % SCENARIO
    return load(SCENARIO)


def test_setup_made_a_whole_stamped_scenario(scenario):
    info = scenario.info
    assert (info.seed, info.fps, info.width, info.height) == (SEED, 10.0, 640, 480)
    images = sorted(glob.glob(os.path.join(SCENARIO, "images", "*.png")))
    assert len(images) == info.frames == len(scenario.poses) == len(scenario.frames) > 100
    assert [os.path.join(SCENARIO, "images", "%06d.png" % k) for k in range(info.frames)] == images
    for path in (images[0], images[-1]):
        assert cv2.imread(path).shape == (480, 640, 3)
    stamp = open(os.path.join(SCENARIO, ".rescue-stamp")).read().strip()
    assert re.fullmatch(r"[0-9a-f]{64}", stamp)
    # no leftovers of the atomic write beside it
    assert not glob.glob(SCENARIO + ".*")


def test_people_standing_and_walking_and_a_moving_camera(scenario):
    kinds = [p["kind"] for p in scenario.info.people]
    assert "standing" in kinds and "walking" in kinds
    positions = np.array([pose[:3, 3] for pose in scenario.poses])
    assert np.linalg.norm(positions[-1] - positions[0]) > 1.0
    assert scenario.info.path_length_m > 5.0
    assert scenario.info.camera_height_m > 0


def test_the_calibration_the_demo_uses(scenario):
    for name in ("calib.txt", "camera_info.yaml"):
        camera = load_calibration(os.path.join(SCENARIO, name))
        assert np.allclose([camera.fx, camera.fy, camera.cx, camera.cy],
                           [scenario.K[0, 0], scenario.K[1, 1], scenario.K[0, 2], scenario.K[1, 2]])
