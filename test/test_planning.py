import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.planning.astar import astar, cost_field, path_cost, reachable_cells

SQRT2 = math.sqrt(2)


@st.composite
def grid_and_cells(draw, density):
    rows = draw(st.integers(1, 30))
    cols = draw(st.integers(1, 30))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    occ = (np.random.default_rng(seed).random((rows, cols)) < density).astype(np.uint8)
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    goal = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    return occ, start, goal


def check_path_legal(occ, path, start, goal):
    assert path[0] == start and path[-1] == goal
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1, "not contiguous"
        if r0 != r1 and c0 != c1:
            sides = [(r0, c1), (r1, c0)]
            assert all(occ[s] == 0 or s in (start, goal) for s in sides), "cut a corner"
    for cell in path[1:-1]:
        assert occ[cell] == 0, "went through an obstacle"
    assert len(set(path)) == len(path)


@pytest.mark.parametrize("density", [0.0, 0.2, 0.4])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_astar_is_optimal_and_legal(density, data):
    occ, start, goal = data.draw(grid_and_cells(density))
    path = astar(occ, start, goal)
    field = cost_field(occ, start)
    if occ[goal] == 0 or goal == start:
        if path is None:
            assert math.isinf(field[goal])
            return
        assert path_cost(path) == pytest.approx(field[goal], abs=1e-9)
    if path is not None:
        check_path_legal(occ, path, start, goal)
    if occ[goal] != 0 and goal != start:
        # An occupied goal is entered from its best legal neighbour.
        best = math.inf
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = goal[0] + dr, goal[1] + dc
                if (dr or dc) and 0 <= r < occ.shape[0] and 0 <= c < occ.shape[1]:
                    if dr and dc and not all(occ[s] == 0 or s == start
                                             for s in [(r, goal[1]), (goal[0], c)]):
                        continue
                    best = min(best, field[r, c] + (SQRT2 if dr and dc else 1.0))
        if math.isinf(best):
            assert path is None
        else:
            assert path_cost(path) == pytest.approx(best, abs=1e-9)


def test_free_grid_octile_distance():
    occ = np.zeros((30, 30), np.uint8)
    path = astar(occ, (29, 15), (0, 0))
    assert path_cost(path) == pytest.approx(15 * SQRT2 + 14)
    field = cost_field(occ, (29, 15))
    rr, cc = np.mgrid[0:30, 0:30]
    dr, dc = np.abs(rr - 29), np.abs(cc - 15)
    assert np.allclose(field, np.maximum(dr, dc) + (SQRT2 - 1) * np.minimum(dr, dc))


def test_no_corner_cutting():
    occ = np.array([[0, 1],
                    [1, 0]], np.uint8)
    assert astar(occ, (0, 0), (1, 1)) is None
    assert math.isinf(cost_field(occ, (0, 0))[1, 1])
    occ = np.array([[0, 1],
                    [0, 0]], np.uint8)
    assert astar(occ, (0, 0), (1, 1)) == [(0, 0), (1, 0), (1, 1)]


def test_wall_forces_detour():
    occ = np.zeros((5, 5), np.uint8)
    occ[2, 0:4] = 1
    path = astar(occ, (4, 0), (0, 0))
    assert (2, 4) in path
    assert path_cost(path) == pytest.approx(cost_field(occ, (4, 0))[0, 0])


def test_start_and_goal_always_enterable():
    occ = np.ones((3, 3), np.uint8)
    assert astar(occ, (1, 1), (1, 1)) == [(1, 1)]
    occ[1, 1] = 1
    occ[0, 1] = 0
    assert astar(occ, (1, 1), (0, 1)) == [(1, 1), (0, 1)]     # occupied start
    occ = np.zeros((3, 3), np.uint8)
    occ[0, 2] = 1
    assert astar(occ, (2, 0), (0, 2))[-1] == (0, 2)            # occupied goal
    assert math.isinf(cost_field(occ, (2, 0))[0, 2])           # but not a place to stand


def test_enclosed_goal_unreachable():
    occ = np.zeros((7, 7), np.uint8)
    occ[1:6, 1:6] = 1
    occ[2:5, 2:5] = 0
    assert astar(occ, (0, 0), (3, 3)) is None
    assert np.isinf(cost_field(occ, (0, 0))[2:5, 2:5]).all()


def test_bad_cells_rejected():
    occ = np.zeros((4, 4), np.uint8)
    with pytest.raises(ValueError, match="goal"):
        astar(occ, (0, 0), (4, 0))
    with pytest.raises(ValueError, match="start"):
        cost_field(occ, (-1, 0))


def test_path_cost():
    assert path_cost([(0, 0)]) == 0
    assert path_cost([(0, 0), (1, 1), (1, 2)]) == pytest.approx(SQRT2 + 1)


@pytest.mark.parametrize("density", [0.2, 0.4, 0.6])
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_reachable_cells_agrees_with_astar(density, data):
    occ, start, _ = data.draw(grid_and_cells(density))
    reach = reachable_cells(occ, start)
    field = cost_field(occ, start)
    free = occ == 0
    free[start] = True
    assert np.array_equal(reach[free], np.isfinite(field[free]))
    for goal in map(tuple, np.argwhere(~free)):
        assert reach[goal] == (astar(occ, start, goal) is not None), goal
