import os

import cv2
import numpy as np
import pytest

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
