import os

import cv2
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.detection.rect_input import anchor_grid, rect_input_shape, reshape_square_yolo
from rescue_vslam.detection.detector import (Detector, check_model_path, detections_from_arrays,
                                    make_detection)
from rescue_vslam.errors import InputError


def test_bus_has_four_people(detector, assets_dir):
    frame = cv2.imread(os.path.join(assets_dir, "bus.jpg"))
    found = detector.detect(frame)
    assert len(found) == 4
    assert all(d.label == "person" and d.class_id == 0 and d.confidence >= 0.25 for d in found)
    assert [d.confidence for d in found] == sorted((d.confidence for d in found), reverse=True)
    h, w = frame.shape[:2]
    for d in found:
        assert 0 <= d.x1 < d.x2 <= w and 0 <= d.y1 < d.y2 <= h
        assert d.cx == pytest.approx((d.x1 + d.x2) / 2) and d.cy == pytest.approx((d.y1 + d.y2) / 2)


def test_zidane_has_two_people(detector, assets_dir):
    found = detector.detect(cv2.imread(os.path.join(assets_dir, "zidane.jpg")))
    assert len(found) == 2
    assert min(d.confidence for d in found) > 0.5


def test_blank_frame_has_nobody(detector):
    assert detector.detect(np.zeros((480, 640, 3), np.uint8)) == []


def test_other_classes_configurable(detector, assets_dir):
    # class 5 = bus in COCO
    buses = Detector(detector.model_path, 0.25, [5]).detect(cv2.imread(os.path.join(assets_dir, "bus.jpg")))
    assert len(buses) >= 1 and all(d.label == "bus" for d in buses)


def test_filter_by_confidence_and_class():
    xyxy = np.array([[0, 0, 10, 20], [5, 5, 15, 15], [1, 1, 3, 3]], float)
    found = detections_from_arrays(xyxy, np.array([0.3, 0.9, 0.2]), np.array([0, 0, 0]),
                                   {0: "person"}, 0.25, [0])
    assert [d.confidence for d in found] == pytest.approx([0.9, 0.3])
    assert (found[1].cx, found[1].cy) == (5.0, 10.0)
    assert detections_from_arrays(xyxy, np.array([0.9] * 3), np.array([2, 2, 0]),
                                  {0: "person"}, 0.25, [0])[0].x1 == 1.0
    assert make_detection(0, "person", 0.5, 0, 0, 4, 6).cy == 3.0


def test_missing_model_is_input_error_without_download(tmp_path):
    with pytest.raises(InputError, match="model not found"):
        Detector(str(tmp_path / "yolo11n.pt"))
    with pytest.raises(InputError, match="model not found"):
        check_model_path("yolo11n.pt")    # a bare name Ultralytics would try to download
    assert not (tmp_path / "yolo11n.pt").exists()


def test_broken_model_files(tmp_path):
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(InputError, match="empty"):
        Detector(str(empty))
    folder = tmp_path / "x_openvino_model"
    folder.mkdir()
    with pytest.raises(InputError, match="no model file"):
        Detector(str(folder))
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a network")
    with pytest.raises(InputError, match="model unreadable"):
        Detector(str(junk))


def test_a_thread_limit_gives_the_same_people_on_fewer_cores(detector, assets_dir):
    """The mission's detector leaves a core to SLAM: OpenVINO compiled again with
    INFERENCE_NUM_THREADS, PyTorch's threads set; the same people, to a tenth of a pixel."""
    import torch
    before = torch.get_num_threads()
    frame = cv2.imread(os.path.join(assets_dir, "bus.jpg"))
    try:
        limited = Detector(detector.model_path, 0.25, [0], threads=1)
        assert limited.threads == 1 and torch.get_num_threads() == 1
        backend = limited.model.predictor.model
        if getattr(backend, "xml", False):
            assert backend.ov_compiled_model.get_property("INFERENCE_NUM_THREADS") == 1
        found, expected = limited.detect(frame), detector.detect(frame)
    finally:
        torch.set_num_threads(before)
    assert len(found) == len(expected) == 4
    for a, b in zip(found, expected):
        assert np.allclose([a.x1, a.y1, a.x2, a.y2], [b.x1, b.y1, b.x2, b.y2], atol=0.1)
        assert abs(a.confidence - b.confidence) < 1e-3


def _iou(a, b):
    w = max(0.0, min(a.x2, b.x2) - max(a.x1, b.x1))
    h = max(0.0, min(a.y2, b.y2) - max(a.y1, b.y1))
    inter = w * h
    return inter / ((a.x2 - a.x1) * (a.y2 - a.y1) + (b.x2 - b.x1) * (b.y2 - b.y1) - inter)


@pytest.fixture(scope="module")
def fitted_detector(detector):
    return Detector(detector.model_path, 0.25, [0], fit_input=True)


@pytest.mark.parametrize("name, network_input", [("bus.jpg", (640, 480)),
                                                 ("zidane.jpg", (384, 640))])
def test_the_frames_aspect_finds_the_squares_people(fitted_detector, detector, assets_dir,
                                                    name, network_input):
    """A static 640x640 OpenVINO export given the frame's aspect (no letterbox rows) finds
    the same people as with the square letterbox, in the same places."""
    frame = cv2.imread(os.path.join(assets_dir, name))
    fitted, square = fitted_detector.detect(frame), detector.detect(frame)
    if not os.path.isdir(detector.model_path):
        pytest.skip("not an OpenVINO export: Ultralytics pads to the stride itself")
    # (the default, image and video mode's and the ROS node's, keeps the square)
    assert fitted_detector.network_input == network_input and detector.network_input is None
    assert len(fitted) == len(square) >= 2
    for person in square:
        best = max(fitted, key=lambda d: _iou(d, person))
        assert _iou(best, person) > 0.85
        assert abs(best.confidence - person.confidence) < 0.2


def test_each_frame_size_gets_its_own_input(fitted_detector):
    if not os.path.isdir(fitted_detector.model_path):
        pytest.skip("not an OpenVINO export")
    for (h, w), expected in (((480, 640), (480, 640)), ((370, 1226), (224, 640)),
                             ((640, 640), (640, 640)), ((480, 640), (480, 640))):
        assert fitted_detector.detect(np.zeros((h, w, 3), np.uint8)) == []
        assert fitted_detector.network_input == expected


def test_the_missions_detector_is_fitted_and_leaves_a_core(detector):
    from rescue_vslam.detection.detector import beside_slam_threads, mission_detector
    import torch
    before = torch.get_num_threads()
    try:
        made = mission_detector(detector.model_path, 0.25, [0])
        assert made.fit_input and made.threads == beside_slam_threads()
    finally:
        torch.set_num_threads(before)


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 5000), st.integers(1, 5000))
def test_rect_input_keeps_the_squares_scale(h, w):
    rows, cols = rect_input_shape(h, w)
    assert rows % 32 == 0 and cols % 32 == 0 and max(rows, cols) == 640
    scale = 640.0 / max(h, w)
    # Ultralytics' letterbox scales by min(rows / h, cols / w): the square's scale, and the
    # padding is under one stride on the short side
    assert min(rows / h, cols / w) == pytest.approx(scale)
    assert -1e-6 < min(rows, cols) - min(h, w) * scale < 32 + 1e-6


def test_anchor_grid_counts_every_cell():
    anchors, strides = anchor_grid(480, 640)
    assert anchors.shape == (1, 2, 60 * 80 + 30 * 40 + 15 * 20) and strides.shape == (1, 1, 6300)
    assert anchors[0, :, 0].tolist() == [0.5, 0.5] and anchors[0, :, 80].tolist() == [0.5, 1.5]
    assert strides[0, 0, 4799] == 8 and strides[0, 0, 4800] == 16 and strides[0, 0, -1] == 32
    assert anchors[0, 0, -1] == 19.5 and anchors[0, 1, -1] == 14.5


def test_a_graph_without_yolos_anchors_is_left_alone():
    ov = pytest.importorskip("openvino")
    from openvino import opset13 as ops
    image = ops.parameter([1, 3, 64, 64], np.float32)
    conv = ops.convolution(image, ops.constant(np.ones((4, 3, 3, 3), np.float32)),
                           [1, 1], [1, 1], [1, 1], [1, 1])
    model = ov.Model([conv], [image])
    with pytest.raises(ValueError, match="no anchor constants"):
        reshape_square_yolo(model, 32, 64)
    with pytest.raises(ValueError, match="multiple of the stride"):
        reshape_square_yolo(model, 48, 64)
