"""Grids of the image plane as ROS OccupancyGrid data, without ROS: pure numpy helpers the
planner node uses to fill ``nav_msgs/OccupancyGrid`` and place markers (docs/interfaces.md §5).

The navigation grid (rows x cols over the frame) is laid out in a plane in front of the camera
(the camera's optical frame: x right, y down, z forward), one cell = ``resolution`` metres, so
cell (row, col) sits at x = (col + 0.5)·res + x0, y = (row + 0.5)·res + y0 with the grid
centred on the optical axis. OccupancyGrid data is row-major from the origin along +x then +y,
which in that frame is exactly the image's row-major order: no flipping.

Values: occupancy 0 free / 100 occupied; cost field 0..99 scaled by the largest finite cost
(like global_planner's published potential), -1 unreachable.
"""

from typing import Tuple

import numpy as np

FREE = 0
OCCUPIED = 100
UNKNOWN = -1
COST_MAX = 99


def occupancy_data(occupancy: np.ndarray) -> np.ndarray:
    """Flat int8 OccupancyGrid data: 0 where the cell is free, 100 where it is occupied."""
    occ = np.asarray(occupancy)
    if occ.ndim != 2:
        raise ValueError("occupancy must be 2-D, got shape %r" % (occ.shape,))
    return np.where(occ != 0, OCCUPIED, FREE).astype(np.int8).ravel()


def cost_field_data(cost: np.ndarray) -> np.ndarray:
    """Flat int8 OccupancyGrid data of a cost field: round(99·cost / max finite cost), -1 where
    the cost is infinite (unreachable) or NaN; all zeros when the largest finite cost is 0."""
    cost = np.asarray(cost, dtype=np.float64)
    if cost.ndim != 2:
        raise ValueError("cost field must be 2-D, got shape %r" % (cost.shape,))
    finite = np.isfinite(cost)
    out = np.full(cost.shape, UNKNOWN, dtype=np.int8)
    if finite.any():
        top = float(cost[finite].max())
        scaled = np.zeros(cost.shape) if top <= 0 else np.clip(cost, 0.0, top) * (COST_MAX / top)
        out[finite] = np.rint(scaled[finite]).astype(np.int8)
    return out.ravel()


def grid_origin(rows: int, cols: int, resolution: float) -> Tuple[float, float]:
    """(x0, y0) of the grid's corner cell so that the grid is centred on (0, 0)."""
    return -cols * resolution / 2.0, -rows * resolution / 2.0


def cell_position(row: float, col: float, rows: int, cols: int,
                  resolution: float) -> Tuple[float, float]:
    """(x, y) in the grid's frame of the centre of cell (row, col)."""
    x0, y0 = grid_origin(rows, cols, resolution)
    return x0 + (col + 0.5) * resolution, y0 + (row + 0.5) * resolution
