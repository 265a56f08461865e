import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.errors import InputError
from rescue_vslam.slam.camera import PinholeCamera, load_calibration, scale_for_size

CAMERA_INFO = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [500.0, 0.0, 320.5, 0.0, 505.0, 240.25, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.2, 0.05, 0.001, -0.002, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [500.0, 0.0, 320.5, 0.0, 0.0, 505.0, 240.25, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_kitti_calib_labelled_and_unlabelled(tmp_path):
    row = "7.070912e+02 0 6.018873e+02 0 0 7.070912e+02 1.831104e+02 0 0 0 1 0"
    a = tmp_path / "calib.txt"
    a.write_text("P0: %s\nP1: %s\n" % (row, row))
    b = tmp_path / "calib_plain.txt"
    b.write_text(row + "\n" + row + "\n")
    for path in (a, b):
        cam = load_calibration(str(path))
        assert cam.fx == pytest.approx(707.0912)
        assert cam.cx == pytest.approx(601.8873)
        assert cam.cy == pytest.approx(183.1104)
        assert not cam.has_distortion


def test_camera_info_yaml_with_distortion(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text(CAMERA_INFO)
    cam = load_calibration(str(path))
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (500.0, 505.0, 320.5, 240.25)
    assert (cam.width, cam.height) == (640, 480)
    assert cam.has_distortion
    # distortion moves off-centre pixels, undistort inverts it
    ideal = np.array([[50.0, 40.0], [600.0, 400.0], [320.5, 240.25]])
    raw = cam.distort(ideal)
    assert np.linalg.norm(raw[0] - ideal[0]) > 5.0
    assert np.allclose(raw[2], ideal[2], atol=1e-6)
    assert np.allclose(cam.undistort(raw), ideal, atol=1e-3)
    with pytest.raises(InputError, match="1000x1000"):
        scale_for_size(cam, (1000, 1000))


@pytest.mark.parametrize("text, match", [
    ("", "empty"),
    ("P0: 1 2 3\n", "12 numbers"),
    ("P0: a b c d e f g h i j k l\n", "not a list of numbers"),
    ("P1: 1 0 0 0 0 1 0 0 0 0 1 0\n", "no P0"),
])
def test_bad_kitti_calibration(tmp_path, text, match):
    path = tmp_path / "calib.txt"
    path.write_text(text)
    with pytest.raises(InputError, match=match):
        load_calibration(str(path))


def test_bad_camera_info(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text("image_width: 640\ncamera_matrix: {data: [1, 2, 3]}\n")
    with pytest.raises(InputError, match="camera_matrix"):
        load_calibration(str(path))
    with pytest.raises(InputError, match="not found"):
        load_calibration(str(tmp_path / "missing.txt"))


@settings(max_examples=60, deadline=None)
@given(u=st.floats(0, 1226), v=st.floats(0, 370), z=st.floats(0.1, 200.0))
def test_project_unproject_round_trip(u, v, z):
    cam = PinholeCamera(707.0912, 707.0912, 601.8873, 183.1104, 1226, 370)
    X = cam.unproject(np.array([[u, v]]), np.array([z]))
    assert X[0, 2] == pytest.approx(z)
    assert np.allclose(cam.project(X), [[u, v]], atol=1e-6)


def test_the_one_projection_against_a_hand_computation():
    """geometry.project: K (R X + t) divided by depth, for world points seen from a pose and
    for points already in the camera frame; a depth below the bound divided as the bound."""
    from rescue_vslam.slam.geometry import make_T, project
    K4 = (500.0, 400.0, 320.0, 240.0)
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    T_cw = make_T(R, [0.5, 0.0, 1.0])
    X = np.array([[1.0, -2.0, 4.0],    # camera frame: (2 + 0.5, 1, 4 + 1) = (2.5, 1, 5)
                  [0.0, 0.0, -1.0]])   # camera frame: (0.5, 0, 0), on the camera's plane
    uv, z = project(X, K4, T_cw)
    assert z.tolist() == [5.0, 0.0]
    assert uv[0].tolist() == [500.0 * 2.5 / 5.0 + 320.0, 400.0 * 1.0 / 5.0 + 240.0]  # 570, 320
    assert uv[1].tolist() == [500.0 * 0.5 / 1e-9 + 320.0, 240.0]  # divided as min_depth
    behind = np.array([[1.0, 2.0, -2.0]])
    uv_b, z_b = project(behind, K4, min_depth=None)
    assert z_b.tolist() == [-2.0] and uv_b.tolist() == [[320.0 - 250.0, 240.0 - 400.0]]
    assert project(behind, K4, min_depth=0.5)[0].tolist() == [[320.0 + 1000.0, 240.0 + 1600.0]]
    cam = PinholeCamera(*K4)
    assert cam.project(X[:1] @ R.T + [0.5, 0.0, 1.0]).tolist() == [uv[0].tolist()]
    empty_uv, empty_z = project(np.zeros((0, 3)), K4, T_cw)
    assert empty_uv.shape == (0, 2) and empty_z.shape == (0,)
