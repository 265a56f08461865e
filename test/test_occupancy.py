import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rescue_vslam.planning.occupancy import build_occupancy, cell_bounds


def reference_occupancy(mask, rows, cols):
    """The paper's loop, written plainly: any non-zero pixel in the rounded cell bounds."""
    h, w = mask.shape
    out = np.zeros((rows, cols), np.uint8)
    for r in range(rows):
        for c in range(cols):
            y0, y1 = int(round(r * h / rows)), int(round((r + 1) * h / rows))
            x0, x1 = int(round(c * w / cols)), int(round((c + 1) * w / cols))
            out[r, c] = 1 if np.any(mask[y0:y1, x0:x1]) else 0
    return out


def test_no_mask_is_all_free():
    occ = build_occupancy(None, 30, 30)
    assert occ.shape == (30, 30) and occ.dtype == np.uint8 and not occ.any()


def test_rounded_bounds_on_odd_size():
    # 31 px over 30 cells: round(i*31/30); 1.5 rounds to 2 (half to even), 2.5 to 2
    edges = cell_bounds(31, 30)
    assert edges[0] == 0 and edges[-1] == 31
    assert list(edges[:4]) == [0, 1, 2, 3] and edges[15] == 16 and edges[29] == 30
    assert np.all(np.diff(edges) >= 1)
    assert list(cell_bounds(5, 2)) == [0, 2, 5]     # 2.5 -> 2
    assert list(cell_bounds(7, 2)) == [0, 4, 7]     # 3.5 -> 4


@pytest.mark.parametrize("h,w", [(577, 769), (31, 31), (370, 1226), (59, 61)])
def test_single_pixel_marks_exactly_its_cell(h, w):
    ys, xs = cell_bounds(h, 30), cell_bounds(w, 30)
    for (y, x) in [(0, 0), (h - 1, w - 1), (ys[7], xs[12]), (ys[7] - 1, xs[12] - 1)]:
        mask = np.zeros((h, w), np.uint8)
        mask[y, x] = 255
        occ = build_occupancy(mask, 30, 30)
        r = np.searchsorted(ys, y, side="right") - 1
        c = np.searchsorted(xs, x, side="right") - 1
        assert occ.sum() == 1 and occ[r, c] == 1


def test_colour_mask_any_channel():
    mask = np.zeros((60, 60, 3), np.uint8)
    mask[0, 0, 2] = 1
    assert build_occupancy(mask, 30, 30)[0, 0] == 1


@settings(max_examples=200, deadline=None)
@given(h=st.integers(1, 90), w=st.integers(1, 90), rows=st.integers(1, 30), cols=st.integers(1, 30),
       density=st.floats(0, 0.05), seed=st.integers(0, 10 ** 6))
def test_matches_the_papers_loop(h, w, rows, cols, density, seed):
    mask = (np.random.default_rng(seed).random((h, w)) < density).astype(np.uint8)
    assert np.array_equal(build_occupancy(mask, rows, cols), reference_occupancy(mask, rows, cols))


@pytest.mark.parametrize("h,w", [(1, 1), (2, 3), (20, 45), (59, 31)])
def test_grid_finer_than_frame(h, w):
    rng = np.random.default_rng(h * 100 + w)
    for _ in range(20):
        mask = (rng.random((h, w)) < 0.3).astype(np.uint8)
        assert np.array_equal(build_occupancy(mask, 30, 30), reference_occupancy(mask, 30, 30))
