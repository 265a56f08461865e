"""Person detection: a thin wrapper over ``ultralytics.YOLO``, one frame at a time.

Any format Ultralytics loads works (``.pt``, an OpenVINO export folder, ``.onnx``, a TensorRT
``.engine``). A model path that does not exist is an input error *before* Ultralytics is asked,
so nothing ever tries to download weights. With ``model_sha256`` the model's hash is checked
before Ultralytics is asked too (:mod:`rescue_vslam.detection.model_hash`): a model is code.
"""

import os
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.paths import PACKAGE_ROOT, package_file
from rescue_vslam.errors import InputError

MODEL_ENV = "RESCUE_VSLAM_MODEL"
DEFAULT_MODEL_CANDIDATES = (
    os.path.join(PACKAGE_ROOT, ".models", "yolo11n_int8_openvino_model"),
    os.path.join(PACKAGE_ROOT, ".models", "yolo11n.pt"),
    os.path.join(os.path.dirname(PACKAGE_ROOT), "shared", "models", "yolo11n_int8_openvino_model"),
    # a catkin install space: <prefix>/share/rescue_vslam/models/ (CMakeLists.txt installs it)
    package_file("models", "yolo11n_int8_openvino_model"),
)


class Detection(NamedTuple):
    class_id: int
    label: str
    confidence: float
    x1: float
    y1: float
    x2: float
    y2: float
    cx: float
    cy: float


def make_detection(class_id: int, label: str, confidence: float,
                   x1: float, y1: float, x2: float, y2: float) -> Detection:
    """A Detection with its box centroid filled in."""
    return Detection(int(class_id), str(label), float(confidence), float(x1), float(y1),
                     float(x2), float(y2), (x1 + x2) / 2.0, (y1 + y2) / 2.0)


def detections_from_arrays(xyxy: np.ndarray, confidences: np.ndarray, class_ids: np.ndarray,
                           names: Dict[int, str], min_conf: float,
                           classes: Optional[Sequence[int]]) -> List[Detection]:
    """Detections from box arrays, kept when confidence >= min_conf and the class is wanted,
    in descending confidence."""
    keep = []
    wanted = None if classes is None else set(int(c) for c in classes)
    for box, conf, cls in zip(np.asarray(xyxy, dtype=float), np.asarray(confidences, dtype=float),
                              np.asarray(class_ids)):
        cls = int(cls)
        if conf < min_conf or (wanted is not None and cls not in wanted):
            continue
        keep.append(make_detection(cls, names.get(cls, str(cls)), conf, *box[:4]))
    keep.sort(key=lambda d: -d.confidence)
    return keep


def default_model_path() -> str:
    """$RESCUE_VSLAM_MODEL, else the model ./rescue setup placed in .models/, else ../shared's."""
    env = os.environ.get(MODEL_ENV)
    if env:
        return env
    for candidate in DEFAULT_MODEL_CANDIDATES:
        if os.path.exists(candidate):
            return candidate
    raise InputError("no YOLO model found: put yolo11n.pt or an export folder in %s, "
                     "or pass --model PATH (or model_path in --config; ROS: model:=PATH)"
                     % os.path.join(PACKAGE_ROOT, ".models"))


def check_model_path(path: str) -> str:
    """The path, if it looks like something Ultralytics can load; else an InputError."""
    if not os.path.exists(path):
        raise InputError("model not found: %s" % path)
    if os.path.isdir(path):
        if not any(name.endswith((".xml", ".onnx", ".engine", ".pt", ".tflite", ".param"))
                   for name in os.listdir(path)):
            raise InputError("model folder holds no model file: %s" % path)
    elif os.path.getsize(path) == 0:
        raise InputError("model file is empty: %s" % path)
    elif not os.access(path, os.R_OK):
        raise InputError("model file unreadable: %s" % path)
    return path


def beside_slam_threads() -> int:
    """Inference threads for a detector that shares the machine with SLAM in one process (the
    mission): all cores but one, which SLAM's tracking keeps (docs/experiments.md, "The
    detector on one core")."""
    return max(1, (os.cpu_count() or 2) - 1)


def limit_inference_threads(model, threads: int) -> None:
    """Run ``model`` (an ultralytics.YOLO that has predicted once) on ``threads`` CPU threads:
    PyTorch's thread count (the whole process: Ultralytics' pre- and post-processing, and
    .pt models), and for an OpenVINO export its compiled model again, for the CPU device
    with INFERENCE_NUM_THREADS (Ultralytics compiles it for AUTO with no thread limit)."""
    import torch
    torch.set_num_threads(threads)
    backend = getattr(getattr(model, "predictor", None), "model", None)
    if getattr(backend, "xml", False) and getattr(backend, "ov_model", None) is not None:
        import openvino as ov
        backend.ov_compiled_model = ov.Core().compile_model(
            backend.ov_model, "CPU",
            {"PERFORMANCE_HINT": "LATENCY", "INFERENCE_NUM_THREADS": threads})


def mission_detector(model_path: Optional[str], min_conf: float, classes: Optional[Sequence[int]],
                     model_sha256: Optional[str] = None) -> "Detector":
    """The detector as the mission runs it beside SLAM in one process: one core left to
    tracking (:func:`beside_slam_threads`) and the input fitted to the frame (a quarter less
    work at 640x480: docs/experiments.md, "The detector's square export given the frame's
    aspect")."""
    return Detector(model_path, min_conf, classes, model_sha256=model_sha256,
                    threads=beside_slam_threads(), fit_input=True)


class Detector:
    """YOLO detector keeping ``classes`` (COCO ids; person = 0) at ``min_conf`` or above.
    With ``model_sha256``, a model whose SHA-256 differs is an InputError before it loads.
    ``fit_input`` gives a static square OpenVINO export an input of each frame's aspect, as
    Ultralytics does for ``.pt`` models: the mission's detector (:func:`mission_detector`).
    Off, the export's square letterbox, as image and video mode and the ROS node have always
    run it (their outputs on the paper's examples stay as they were)."""

    def __init__(self, model_path: Optional[str] = None, min_conf: float = 0.25,
                 classes: Optional[Sequence[int]] = (0,), imgsz: Optional[int] = None,
                 model_sha256: Optional[str] = None, threads: Optional[int] = None,
                 fit_input: bool = False):
        self.model_path = check_model_path(model_path or default_model_path())
        # (imported here: `python -m rescue_vslam.detection.model_hash` then runs cleanly)
        from rescue_vslam.detection.model_hash import check_model_sha256
        check_model_sha256(self.model_path, model_sha256)
        self.min_conf = float(min_conf)
        self.classes = None if classes is None else [int(c) for c in classes]
        self.imgsz = imgsz
        self.fit_input = bool(fit_input)
        self._input = None      # the network input fit_input chose (see network_input)
        try:
            from ultralytics import YOLO
            self.model = YOLO(self.model_path, task="detect")
            # Ultralytics opens exported models lazily: one warm-up frame turns a broken file
            # into an error here (not mid-run) and takes the first-call cost out of the loop.
            self.model.predict(np.zeros((64, 64, 3), np.uint8), **self.predict_kwargs())
        except Exception as exc:  # Ultralytics raises many types for a bad file
            raise InputError("model unreadable: %s (%s)" % (self.model_path,
                                                            str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
        self.threads = int(threads) if threads else None
        if self.threads:
            limit_inference_threads(self.model, self.threads)
        self._rect = {}   # frame (rows, cols) -> (network input (rows, cols), compiled model)
        self._square = None

    @property
    def network_input(self) -> Optional[Tuple[int, int]]:
        """(rows, cols) the network was last given with ``fit_input`` on an OpenVINO export
        (the frame's aspect, or the export's square); None otherwise."""
        return self._input

    def _fit_input(self, frame_shape) -> None:
        """Give a static square OpenVINO export an input of the frame's aspect (its letterbox
        padding is work for nothing: :mod:`rescue_vslam.detection.rect_input`). Compiled
        once per frame size; any other model, a graph that cannot be reshaped, or an
        ``imgsz`` of the caller's keeps Ultralytics' own input."""
        backend = getattr(getattr(self.model, "predictor", None), "model", None)
        if self.imgsz or not self.fit_input or not getattr(backend, "xml", False) \
                or getattr(backend, "ov_model", None) is None:
            return
        if self._square is None:
            shape = backend.ov_model.get_parameters()[0].get_partial_shape()
            size = None if shape.is_dynamic or len(shape) != 4 else \
                (int(shape[2].get_length()), int(shape[3].get_length()))
            self._square = (size, backend.ov_compiled_model)
        key = tuple(int(v) for v in frame_shape[:2])
        if key not in self._rect:
            self._rect[key] = self._compile_rect(backend, key, self._square[0])
        # (Ultralytics keeps the last call's imgsz: the square's size is passed as well)
        self._input, backend.ov_compiled_model = self._rect[key] or self._square

    def _compile_rect(self, backend, frame_shape, square):
        """(network input, compiled model) for frames of ``frame_shape``, from a copy of the
        backend's model reshaped; None where the square (``square`` = its (rows, cols), None
        for a dynamic model) is that input already or the graph cannot be reshaped."""
        if square is None or square[0] != square[1]:
            return None
        import openvino as ov
        from rescue_vslam.detection.rect_input import rect_input_shape, reshape_square_yolo
        stride = int(max(getattr(backend, "stride", 32) or 32, 32))
        rows, cols = rect_input_shape(frame_shape[0], frame_shape[1], square[1], stride)
        if (rows, cols) == square:
            return None
        config = {"PERFORMANCE_HINT": "LATENCY"}
        if self.threads:
            config["INFERENCE_NUM_THREADS"] = self.threads
        try:
            model = backend.ov_model.clone()      # the backend's own stays square
            reshape_square_yolo(model, rows, cols)
            compiled = ov.Core().compile_model(model, "CPU" if self.threads else "AUTO", config)
        except (ValueError, RuntimeError):
            return None      # the square letterbox, as Ultralytics does it
        return (rows, cols), compiled

    def predict_kwargs(self) -> dict:
        kwargs = dict(conf=self.min_conf, classes=self.classes, batch=1, verbose=False)
        if self.imgsz:
            kwargs["imgsz"] = self.imgsz
        elif self._input:
            kwargs["imgsz"] = self._input
        return kwargs

    def detect(self, frame_bgr: np.ndarray) -> List[Detection]:
        """Detections in one BGR frame, most confident first."""
        # (``self.model.names`` is not read before the first predict: for exported models that
        # would set the backend up with Ultralytics' default batch of 16.)
        self._fit_input(frame_bgr.shape)
        result = self.model.predict(frame_bgr, **self.predict_kwargs())[0]
        boxes = result.boxes
        if boxes is None or len(boxes) == 0:
            return []
        return detections_from_arrays(boxes.xyxy.cpu().numpy(), boxes.conf.cpu().numpy(),
                                      boxes.cls.cpu().numpy(), result.names, self.min_conf,
                                      self.classes)
