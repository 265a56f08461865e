"""Intrinsics from a sensor_msgs/CameraInfo (rescue_vslam_ros.calibration): the
distortion_model is read, what the library cannot model is refused in one line, and a missing
calibration names the launch args to set. Needs the ROS messages (./rescue env / test)."""

import numpy as np
import pytest

try:
    from sensor_msgs.msg import CameraInfo
    from rescue_vslam_ros import calibration
except ImportError as exc:  # no ROS here
    pytest.skip("ROS messages not importable (%s): run through ./rescue test or ./rescue env"
                % exc, allow_module_level=True)

from rescue_vslam.errors import InputError


def _info(model, D, K=(400.0, 0, 320.0, 0, 402.0, 240.0, 0, 0, 1), size=(640, 480)):
    info = CameraInfo()
    info.width, info.height = size
    info.K = list(K)
    info.D = list(D)
    info.distortion_model = model
    return info


@pytest.mark.parametrize("model, D", [
    ("plumb_bob", [-0.3, 0.1, 0.001, 0.002, -0.02]),
    ("rational_polynomial", [0.9, -0.1, 0.001, -0.002, 0.02, 1.2, 0.05, 0.01]),
    ("equidistant", [-0.02, 0.01, -0.004, 0.0005]),
])
def test_each_model_comes_through_whole(model, D):
    cam = calibration.camera_from_info(_info(model, D), "slam_node")
    assert cam.model == model and cam.dist.tolist() == pytest.approx(D)
    assert (cam.width, cam.height) == (640, 480)
    corner = np.array([[10.0, 12.0]])
    assert np.allclose(cam.undistort(cam.distort(corner)), corner, atol=1e-3)


@pytest.mark.parametrize("model, D, match", [
    ("fov", [0.9], "distortion_model 'fov' is not supported"),
    ("plumb_bob", [0.1, 0.2, 0.0, 0.0, 0.1, 0.5, 0.0, 0.0], "plumb_bob takes 5"),
    ("equidistant", [0.1, 0.2, 0.1], "equidistant takes 4"),
])
def test_what_cannot_be_modelled_is_refused(model, D, match):
    with pytest.raises(InputError, match=match) as info:
        calibration.camera_from_info(_info(model, D), "slam_node")
    message = str(info.value)
    assert message.startswith("slam_node: camera/camera_info") and "\n" not in message


def test_no_calibration_names_the_launch_args():
    info = _info("", [], K=[0.0] * 9)
    assert not calibration.has_calibration(info)
    with pytest.raises(InputError) as got:
        calibration.camera_from_info(info, "slam_node")
    assert "camera_info:=" in str(got.value) and "calibration:=" in str(got.value)
    assert calibration.has_calibration(_info("", []))
