import math

import numpy as np
import pytest

from rescue_vslam.planning import gridmaps
from rescue_vslam.planning.astar import cost_field


def test_occupancy_data_is_0_or_100_row_major():
    occ = np.zeros((3, 4), dtype=np.uint8)
    occ[0, 1] = 1
    occ[2, 3] = 1
    data = gridmaps.occupancy_data(occ)
    assert data.dtype == np.int8 and data.shape == (12,)
    assert set(data.tolist()) == {0, 100}
    assert data[1] == 100 and data[2 * 4 + 3] == 100 and data.sum() == 200


def test_cost_field_scaled_to_0_99_with_unreachable_minus_one():
    occ = np.zeros((5, 5), dtype=np.uint8)
    occ[:, 2] = 1  # a wall: the right part is unreachable from (4, 0)
    cost = cost_field(occ, (4, 0))
    data = gridmaps.cost_field_data(cost).reshape(5, 5)
    assert data[4, 0] == 0
    assert (data[:, 2:] == -1).all()
    finite = data[:, :2]
    assert finite.max() == 99 and finite.min() == 0
    # monotone with the cost it scales
    order = np.argsort(cost[:, :2].ravel(), kind="stable")
    assert (np.diff(finite.ravel()[order].astype(int)) >= 0).all()


def test_cost_field_scaling_values_and_degenerate_cases():
    cost = np.array([[0.0, 1.0], [2.0, np.inf]])
    assert gridmaps.cost_field_data(cost).tolist() == [0, 50, 99, -1]
    assert gridmaps.cost_field_data(np.zeros((2, 2))).tolist() == [0, 0, 0, 0]
    assert gridmaps.cost_field_data(np.full((1, 2), np.inf)).tolist() == [-1, -1]
    assert gridmaps.cost_field_data(np.array([[np.nan, 3.0]])).tolist() == [-1, 99]


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError):
        gridmaps.occupancy_data(np.zeros(4))
    with pytest.raises(ValueError):
        gridmaps.cost_field_data(np.zeros((2, 2, 2)))


def test_cell_positions_centre_the_grid():
    x0, y0 = gridmaps.grid_origin(30, 30, 0.1)
    assert math.isclose(x0, -1.5) and math.isclose(y0, -1.5)
    x, y = gridmaps.cell_position(0, 0, 30, 30, 0.1)
    assert math.isclose(x, -1.45) and math.isclose(y, -1.45)
    x, y = gridmaps.cell_position(29, 29, 30, 30, 0.1)
    assert math.isclose(x, 1.45) and math.isclose(y, 1.45)
    # column moves x, row moves y (image-plane order, no flip)
    xa, ya = gridmaps.cell_position(3, 7, 30, 20, 0.05)
    xb, yb = gridmaps.cell_position(4, 7, 30, 20, 0.05)
    assert math.isclose(xa, xb) and math.isclose(yb - ya, 0.05)
