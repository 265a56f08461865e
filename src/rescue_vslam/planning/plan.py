"""One frame's plan: for given detections, each person's sector, navigation cell, A* path,
path cost, pixel distance, score and rank (docs/interfaces.md §2 and §3).

``plan_frame`` makes a :class:`FramePlan`: one :class:`PersonPlan` per person, in the order of
the detections, plus what belongs to the whole frame (size, occupancy grid, start pixel and
cell, the Dijkstra cost field on demand). The writers (CSV, overlays, plots) and the ROS
messages all read it; ``rescue_vslam_ros.conversions`` rebuilds one from the planner's
messages.

Detections are anything with ``cx``, ``cy`` and ``confidence`` (the detector's ``Detection``
in practice); planning does not import the detector.
"""

import math
from dataclasses import dataclass, field
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.planning.astar import Cell, astar, cost_field, path_cost, reachable_cells
from rescue_vslam.planning.occupancy import build_occupancy
from rescue_vslam.planning.recommendation import rank_by_score, recommendation_scores
from rescue_vslam.planning.sectors import grid_cell, sector_label


@dataclass(frozen=True)
class PersonPlan:
    """One person of a frame and the plan to reach them."""

    index: int                        # position among the frame's detections
    detection: Any                    # the detection (box, centroid, confidence, class)
    sector: str                       # sector label of the centroid, e.g. "B2"
    cell: Cell                        # navigation cell (row, col) of the centroid: the goal
    path: Optional[List[Cell]]        # A* path, start cell first, goal last; None unreachable
    path_length: Optional[float]      # A* path cost in cells; None when unreachable
    pixel_distance: float             # from the start pixel to the centroid
    score: float                      # docs/interfaces.md §3
    rank: int                         # 1 = recommended first

    @property
    def reachable(self) -> bool:
        return self.path is not None


@dataclass
class FramePlan:
    """The plan of one frame: its persons (in detection order) and the per-frame data."""

    width: int
    height: int
    persons: Tuple[PersonPlan, ...]
    occupancy: np.ndarray
    start_px: Tuple[float, float]
    start_cell: Cell
    cost_field: Optional[np.ndarray] = field(default=None, repr=False, compare=False)

    @property
    def ranked(self) -> List[PersonPlan]:
        """The persons by rank, rank 1 first."""
        return sorted(self.persons, key=lambda person: person.rank)

    @property
    def target(self) -> Optional[PersonPlan]:
        """The recommended person (rank 1), or None without detections."""
        return next((person for person in self.persons if person.rank == 1), None)

    @property
    def target_path(self) -> Optional[List[Cell]]:
        target = self.target
        return None if target is None else target.path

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


def plan_frame(detections: Sequence[Any], width: int, height: int, config,
               mask: Optional[np.ndarray] = None, occupancy: Optional[np.ndarray] = None,
               with_cost_field: bool = False) -> FramePlan:
    """Sectors, occupancy, A* path per person, scores and ranking for one frame.

    ``config`` is a ``rescue_vslam.params.loader.Config`` (grid sizes, weights, start pixel).
    ``occupancy`` (a precomputed grid) wins over ``mask``; without either all cells are free.
    """
    if occupancy is None:
        occupancy = build_occupancy(mask, config.nav_rows, config.nav_cols)
    start = start_pixel(width, height, config.start_px)
    start_cell = grid_cell(start[0], start[1], width, height, config.nav_rows, config.nav_cols)
    # A* on an unreachable goal expands every reachable cell before it gives up; one
    # labelling pass per frame answers those queries at once (same None as A* would return).
    # (no obstacle: every cell is reachable, and the labelling is skipped)
    reachable = (reachable_cells(occupancy, start_cell) if detections and occupancy.any()
                 else np.ones(occupancy.shape, dtype=bool))
    cells, paths, lengths, distances = [], [], [], []
    for det in detections:
        cell = grid_cell(det.cx, det.cy, width, height, config.nav_rows, config.nav_cols)
        path = astar(occupancy, start_cell, cell) if reachable[cell] else None
        cells.append(cell)
        paths.append(path)
        lengths.append(None if path is None else path_cost(path))
        distances.append(math.hypot(det.cx - start[0], det.cy - start[1]))
    confidences = [d.confidence for d in detections]
    scores = recommendation_scores(confidences, lengths, distances,
                                   config.w_conf, config.w_path, config.w_dist)
    ranks = [0] * len(scores)
    for rank, index in enumerate(rank_by_score(scores, confidences), start=1):
        ranks[index] = rank
    persons = tuple(
        PersonPlan(index, det,
                   sector_label(det.cx, det.cy, width, height, config.grid_rows, config.grid_cols),
                   cells[index], paths[index], lengths[index], distances[index], scores[index],
                   ranks[index])
        for index, det in enumerate(detections))
    plan = FramePlan(width, height, persons, occupancy, start, start_cell)
    if with_cost_field:
        plan.ensure_cost_field()
    return plan
