"""camera_node's camera_info_manager parts (rescue_vslam_ros.camera): URLs, the YAML written
by set_camera_info, the checks on a calibration sent to it, and a new calibration in use at
once. Needs sensor_msgs (./rescue env); skipped otherwise."""

import os

import pytest
import yaml

try:
    from sensor_msgs.msg import CameraInfo
except ImportError as exc:
    pytest.skip("sensor_msgs not importable (%s): run through ./rescue env" % exc,
                allow_module_level=True)

from rescue_vslam.errors import InputError
from rescue_vslam_ros import camera


def info(width=640, height=480, fx=500.0):
    msg = CameraInfo(width=width, height=height, distortion_model="plumb_bob")
    msg.K = [fx, 0, 320.5, 0, fx * 1.01, 240.25, 0, 0, 1]
    msg.D = [0.1, -0.02, 0.001, 0.0, 0.0]
    msg.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    msg.P = [fx, 0, 320.5, 0, 0, fx * 1.01, 240.25, 0, 0, 0, 1, 0]
    return msg


def test_url_path():
    assert camera.url_path("file:///tmp/cam.yaml") == "/tmp/cam.yaml"
    found = camera.url_path("package://rescue_vslam/config/cam.yaml",
                            find_package=lambda name: "/opt/pkgs/" + name)
    assert found == "/opt/pkgs/rescue_vslam/config/cam.yaml"
    for bad in ("http://x/cam.yaml", "file://relative.yaml", "package://", "/tmp/cam.yaml",
                "package://only_package"):
        with pytest.raises(InputError, match="camera_info_url"):
            camera.url_path(bad, find_package=lambda name: "/x")

    def missing(name):
        raise KeyError(name)
    with pytest.raises(InputError, match="not found"):
        camera.url_path("package://nope/cam.yaml", find_package=missing)


def test_yaml_is_camera_calibrations_format():
    msg = info()
    data = yaml.safe_load(camera.camera_info_yaml(msg, "front"))
    assert (data["image_width"], data["image_height"], data["camera_name"]) == (640, 480, "front")
    assert data["camera_matrix"] == {"rows": 3, "cols": 3, "data": [float(v) for v in msg.K]}
    assert data["distortion_coefficients"]["data"] == list(msg.D)
    assert data["distortion_coefficients"]["cols"] == 5
    assert data["projection_matrix"]["rows"] == 3 and len(data["projection_matrix"]["data"]) == 12
    assert data["rectification_matrix"]["data"] == [float(v) for v in msg.R]
    assert data["distortion_model"] == "plumb_bob"


def test_check_camera_info():
    assert camera.check_camera_info(info()) is None
    assert "width" in camera.check_camera_info(info(width=0))
    assert "focal" in camera.check_camera_info(info(fx=0.0))
    bad = info()
    bad.K = [float("nan")] + list(bad.K[1:])
    assert "K" in camera.check_camera_info(bad)
    bad = info()
    bad.P = list(bad.P[:11])
    assert "P" in camera.check_camera_info(bad)


def test_replace_is_used_at_once():
    follower = camera.CameraInfoFollower(None, "cam")
    before = follower.for_frame(640, 480)
    assert list(before.K) == [0.0] * 9 and follower.last_size == (640, 480)
    follower.replace(info(fx=700.0))
    after = follower.for_frame(640, 480)
    assert after.K[0] == 700.0 and after.header.frame_id == "cam"
    half = follower.for_frame(320, 240)          # the new calibration, scaled
    assert half.K[0] == pytest.approx(350.0)
    with pytest.raises(InputError):
        follower.for_frame(640, 360)             # another aspect ratio


def test_written_file_reads_back(tmp_path):
    path = os.path.join(str(tmp_path), "cam.yaml")
    with open(path, "w") as handle:
        handle.write(camera.camera_info_yaml(info(fx=612.0)))
    data = yaml.safe_load(open(path))
    assert data["camera_matrix"]["data"][0] == 612.0
