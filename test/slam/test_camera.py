import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.errors import InputError
from rescue_vslam.slam.camera import (PinholeCamera, check_distortion, load_calibration,
                                     scale_for_size)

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


# ---- distortion models (plumb_bob, rational_polynomial, equidistant) ----

LENSES = {
    # a wide-ish webcam, a rational lens, a fisheye: strong enough that a wrong model shows
    "plumb_bob": [-0.28, 0.09, 0.0012, -0.0008, -0.012],
    "rational_polynomial": [0.9, -0.1, 0.001, -0.002, 0.02, 1.2, 0.05, 0.01],
    "equidistant": [-0.02, 0.01, -0.004, 0.0005],
}


def _lens(model, width=640, height=480):
    return PinholeCamera(420.0, 421.0, 319.5, 241.0, width, height, LENSES[model], model)


@pytest.mark.parametrize("model", sorted(LENSES))
@settings(max_examples=80, deadline=None)
@given(u=st.floats(20, 620), v=st.floats(20, 460))
def test_undistort_inverts_distort_for_each_model(model, u, v):
    cam = _lens(model)
    ideal = np.array([[u, v]])
    raw = cam.distort(ideal)
    assert np.all(np.isfinite(raw))
    assert np.allclose(cam.undistort(raw), ideal, atol=1e-3)


@pytest.mark.parametrize("model", sorted(LENSES))
def test_each_model_is_its_own_not_plumb_bob(model):
    """A corner pixel lands elsewhere under each model: the coefficients are read as the model
    says, not as five plumb_bob numbers (what the node did before: D[:5])."""
    cam = _lens(model)
    corner = np.array([[40.0, 30.0]])
    moved = cam.distort(corner)
    assert np.linalg.norm(moved - corner) > 2.0
    if model != "plumb_bob":
        # the same numbers cut to plumb_bob's five (four for the fisheye's)
        as_plumb_bob = PinholeCamera(420.0, 421.0, 319.5, 241.0, 640, 480, LENSES[model][:5],
                                     "plumb_bob")
        assert np.linalg.norm(as_plumb_bob.distort(corner) - moved) > 1.0


def test_fisheye_matches_the_equidistant_formula():
    """theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), by hand."""
    cam = _lens("equidistant")
    k = LENSES["equidistant"]
    x, y = 0.8, -0.3                         # a normalised ray
    r = np.hypot(x, y)
    th = np.arctan(r)
    thd = th * (1 + k[0] * th ** 2 + k[1] * th ** 4 + k[2] * th ** 6 + k[3] * th ** 8)
    expect = [cam.fx * x * thd / r + cam.cx, cam.fy * y * thd / r + cam.cy]
    got = cam.distort(np.array([[cam.fx * x + cam.cx, cam.fy * y + cam.cy]]))
    assert np.allclose(got, [expect], atol=1e-6)


@pytest.mark.parametrize("model, coefficients, match", [
    ("kannala_brandt", [0.1, 0.0, 0.0, 0.0], "distortion_model 'kannala_brandt' is not supported"),
    ("plumb_bob", [0.1, 0.2, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0], "plumb_bob takes 5 coefficients"),
    ("rational_polynomial", [0.1, 0.2, 0.0, 0.0, 0.01], "rational_polynomial takes 8"),
    ("equidistant", [0.1, 0.2, 0.3, 0.4, 0.5], "equidistant takes 4"),
    ("plumb_bob", [0.1, float("nan"), 0, 0, 0], "non-finite"),
])
def test_what_cannot_be_modelled_is_refused_in_one_line(model, coefficients, match):
    with pytest.raises(InputError, match=match) as info:
        check_distortion(model, coefficients, "calibration x.yaml")
    assert "\n" not in str(info.value) and str(info.value).startswith("calibration x.yaml")


@pytest.mark.parametrize("model, coefficients, want_model, want", [
    ("plumb_bob", [0.1, 0.2, 0.0, 0.0], "plumb_bob", [0.1, 0.2, 0, 0, 0]),         # 4 padded
    ("plumb_bob", [0.1, 0.2, 0, 0, 0.3, 0, 0, 0], "plumb_bob", [0.1, 0.2, 0, 0, 0.3]),  # padded D
    ("", [0.1, 0, 0, 0, 0], "plumb_bob", [0.1, 0, 0, 0, 0]),                     # ROS default
    ("whatever", [0, 0, 0, 0], "plumb_bob", [0, 0, 0, 0, 0]),                     # no distortion
    ("equidistant", [], "equidistant", [0, 0, 0, 0]),
])
def test_what_can_be_modelled_is_normalised(model, coefficients, want_model, want):
    got_model, got = check_distortion(model, coefficients)
    assert got_model == want_model and got.tolist() == pytest.approx(want)


@pytest.mark.parametrize("model", sorted(LENSES))
def test_camera_info_yaml_reads_each_model(tmp_path, model):
    text = CAMERA_INFO.replace("distortion_model: plumb_bob", "distortion_model: " + model) \
        .replace("cols: 5\n  data: [-0.2, 0.05, 0.001, -0.002, 0.0]",
                 "cols: %d\n  data: %r" % (len(LENSES[model]), LENSES[model]))
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    cam = load_calibration(str(path))
    assert cam.model == model and cam.dist.tolist() == pytest.approx(LENSES[model])


def test_camera_info_yaml_with_an_unknown_model_is_refused(tmp_path):
    path = tmp_path / "cam.yaml"
    path.write_text(CAMERA_INFO.replace("distortion_model: plumb_bob",
                                        "distortion_model: double_sphere"))
    with pytest.raises(InputError, match=r"cam.yaml: distortion_model 'double_sphere'"):
        load_calibration(str(path))


@settings(max_examples=60, deadline=None)
@given(s=st.sampled_from([0.25, 0.5, 0.75, 1.5, 2.0]), u=st.floats(0, 1), v=st.floats(0, 1))
def test_a_scaled_calibration_sees_the_same_rays(s, u, v):
    """A calibration scaled to a resized image: the pixel at the same place of the picture
    (pixel centres scaled) undistorts to the same ray."""
    cam = _lens("plumb_bob")
    w, h = int(640 * s), int(480 * s)
    small = scale_for_size(cam, (w, h), allow_scaling=True)
    assert (small.width, small.height) == (w, h) and small.model == cam.model
    px = np.array([[u * 639, v * 479]])
    px_small = (px + 0.5) * [w / 640.0, h / 480.0] - 0.5
    ray = cam.unproject(cam.undistort(px))
    ray_small = small.unproject(small.undistort(px_small))
    assert np.allclose(ray, ray_small, atol=1e-6)


def test_another_aspect_ratio_is_not_scaled():
    cam = _lens("plumb_bob")
    with pytest.raises(InputError, match="another aspect ratio"):
        scale_for_size(cam, (640, 360), allow_scaling=True)
    with pytest.raises(InputError, match="640x480 images, frames are 320x240"):
        scale_for_size(cam, (320, 240))  # scaling not asked for: the CLI's strict check
