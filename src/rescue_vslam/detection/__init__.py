"""Person detection (Ultralytics YOLO), one frame at a time."""

from rescue_vslam.detection.detector import (  # noqa: F401
    DEFAULT_MODEL_CANDIDATES, Detection, Detector, check_model_path, default_model_path,
    detections_from_arrays, make_detection)
