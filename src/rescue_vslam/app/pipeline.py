"""One frame in, one plan out: the detector, then ``plan_frame`` (sectors, occupancy, A* paths,
ranking; see :mod:`rescue_vslam.planning.plan`).

Image mode and video mode are loops around ``Pipeline.process``; the planner node calls
``plan_frame`` itself on the detections it receives.
"""

from typing import Optional

import numpy as np

from rescue_vslam.params.loader import Config
from rescue_vslam.detection.detector import Detector
from rescue_vslam.planning.occupancy import build_occupancy
from rescue_vslam.planning.plan import FramePlan, plan_frame


class Pipeline:
    """Detector + planner with one configuration; ``process`` handles one BGR frame."""

    def __init__(self, config: Config, detector: Optional[Detector] = None,
                 mask: Optional[np.ndarray] = None):
        self.config = config
        self.detector = detector or Detector(config.model_path, config.min_conf, config.classes,
                                              model_sha256=config.model_sha256)
        self.occupancy = build_occupancy(mask, config.nav_rows, config.nav_cols)

    def process(self, frame_bgr: np.ndarray, with_cost_field: bool = False) -> FramePlan:
        height, width = frame_bgr.shape[:2]
        detections = self.detector.detect(frame_bgr)
        return plan_frame(detections, width, height, self.config, occupancy=self.occupancy,
                          with_cost_field=with_cost_field)
