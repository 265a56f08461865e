"""One frame in, one result out: detections -> sectors -> occupancy -> A* paths -> ranking.

Image mode, video mode and the ROS nodes are loops around ``plan_frame`` (planning for given
detections) and ``Pipeline.process`` (detection + planning).
"""

import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.params.loader import Config
from rescue_vslam.detection.detector import Detection, Detector
from rescue_vslam.planning.occupancy import build_occupancy
from rescue_vslam.planning.astar import Cell, astar, cost_field, path_cost, reachable_cells
from rescue_vslam.planning.recommendation import rank_by_score, recommendation_scores
from rescue_vslam.planning.sectors import grid_cell, sector_label


@dataclass
class FrameResult:
    width: int
    height: int
    detections: List[Detection]
    sectors: List[str]
    nav_cells: List[Cell]
    occupancy: np.ndarray
    start_px: Tuple[float, float]
    start_cell: Cell
    paths: List[Optional[List[Cell]]]
    path_lengths: List[Optional[float]]
    pixel_distances: List[float]
    scores: List[float]
    ranking: List[int]
    cost_field: Optional[np.ndarray] = field(default=None, repr=False)

    @property
    def target(self) -> Optional[int]:
        """Index of the recommended detection (rank 1), or None without detections."""
        return self.ranking[0] if self.ranking else None

    @property
    def target_path(self) -> Optional[List[Cell]]:
        return None if self.target is None else self.paths[self.target]

    def rank_of(self, index: int) -> int:
        return self.ranking.index(index) + 1

    def ensure_cost_field(self) -> np.ndarray:
        """The Dijkstra cost field from the start cell (computed once, on first use)."""
        if self.cost_field is None:
            self.cost_field = cost_field(self.occupancy, self.start_cell)
        return self.cost_field


def start_pixel(width: int, height: int, start_px: Optional[Sequence[float]]) -> Tuple[float, float]:
    """The robot's start pixel: the configured one, else bottom centre (W/2, H-1)."""
    if start_px is None:
        return width / 2.0, height - 1.0
    return float(start_px[0]), float(start_px[1])


def plan_frame(detections: Sequence[Detection], width: int, height: int, config: Config,
               mask: Optional[np.ndarray] = None, occupancy: Optional[np.ndarray] = None,
               with_cost_field: bool = False) -> FrameResult:
    """Sectors, occupancy, A* path per person, scores and ranking for one frame.

    ``occupancy`` (a precomputed grid) wins over ``mask``; without either all cells are free.
    """
    if occupancy is None:
        occupancy = build_occupancy(mask, config.nav_rows, config.nav_cols)
    start = start_pixel(width, height, config.start_px)
    start_cell = grid_cell(start[0], start[1], width, height, config.nav_rows, config.nav_cols)
    sectors, cells, paths, lengths, distances = [], [], [], [], []
    # A* on an unreachable goal expands every reachable cell before it gives up; one
    # labelling pass per frame answers those queries at once (same None as A* would return).
    # (no obstacle: every cell is reachable, and the labelling is skipped)
    reachable = (reachable_cells(occupancy, start_cell) if detections and occupancy.any()
                 else np.ones(occupancy.shape, dtype=bool))
    for det in detections:
        sectors.append(sector_label(det.cx, det.cy, width, height, config.grid_rows, config.grid_cols))
        cell = grid_cell(det.cx, det.cy, width, height, config.nav_rows, config.nav_cols)
        cells.append(cell)
        path = astar(occupancy, start_cell, cell) if reachable[cell] else None
        paths.append(path)
        lengths.append(None if path is None else path_cost(path))
        distances.append(math.hypot(det.cx - start[0], det.cy - start[1]))
    confidences = [d.confidence for d in detections]
    scores = recommendation_scores(confidences, lengths, distances,
                                   config.w_conf, config.w_path, config.w_dist)
    result = FrameResult(width, height, list(detections), sectors, cells, occupancy, start,
                         start_cell, paths, lengths, distances, scores,
                         rank_by_score(scores, confidences))
    if with_cost_field:
        result.ensure_cost_field()
    return result


class Pipeline:
    """Detector + planner with one configuration; ``process`` handles one BGR frame."""

    def __init__(self, config: Config, detector: Optional[Detector] = None,
                 mask: Optional[np.ndarray] = None):
        self.config = config
        self.detector = detector or Detector(config.model_path, config.min_conf, config.classes)
        self.occupancy = build_occupancy(mask, config.nav_rows, config.nav_cols)

    def process(self, frame_bgr: np.ndarray, with_cost_field: bool = False) -> FrameResult:
        height, width = frame_bgr.shape[:2]
        detections = self.detector.detect(frame_bgr)
        return plan_frame(detections, width, height, self.config, occupancy=self.occupancy,
                          with_cost_field=with_cost_field)
