import pytest
from hypothesis import given, strategies as st

from rescue_vslam.planning.sectors import cell_label, grid_cell, row_letters, sector_label


@pytest.mark.parametrize("x,y,label", [
    (0, 0, "A1"), (255.9, 191.9, "A1"), (256, 0, "A2"), (511.9, 0, "A2"), (512, 0, "A3"),
    (767, 0, "A3"), (768, 0, "A3"), (5000, 0, "A3"),           # right edge and beyond
    (0, 192, "B1"), (384, 288, "B2"), (0, 384, "C1"), (767, 575, "C3"),
    (768, 576, "C3"), (0, 576, "C1"),                            # bottom edge
    (-3, -3, "A1"),
])
def test_sector_labels_on_768x576(x, y, label):
    assert sector_label(x, y, 768, 576) == label


def test_odd_frame_edges():
    # 100 px wide: columns [0, 33.33), [33.33, 66.67), [66.67, 100)
    assert sector_label(33.3, 0, 100, 100) == "A1"
    assert sector_label(33.34, 0, 100, 100) == "A2"
    assert sector_label(66.66, 0, 100, 100) == "A2"
    assert sector_label(66.67, 0, 100, 100) == "A3"
    assert sector_label(99.999, 99.999, 100, 100) == "C3"


def test_nav_cell_uses_same_rule():
    assert grid_cell(767, 575, 768, 576, 30, 30) == (29, 29)
    assert grid_cell(384, 575, 768, 576, 30, 30) == (29, 15)
    assert grid_cell(25.6, 19.2, 768, 576, 30, 30) == (1, 1)
    assert grid_cell(25.5, 19.1, 768, 576, 30, 30) == (0, 0)


def test_labels():
    assert [cell_label(r, c) for r in range(3) for c in range(3)] == [
        "A1", "A2", "A3", "B1", "B2", "B3", "C1", "C2", "C3"]
    assert row_letters(25) == "Z" and row_letters(26) == "AA"


@given(x=st.floats(0, 2000), y=st.floats(0, 2000), w=st.integers(1, 2000), h=st.integers(1, 2000),
       rows=st.integers(1, 40), cols=st.integers(1, 40))
def test_cell_contains_point(x, y, w, h, rows, cols):
    r, c = grid_cell(x, y, w, h, rows, cols)
    assert 0 <= r < rows and 0 <= c < cols
    if x < w:
        assert c * w / cols <= x * (1 + 1e-12) + 1e-9 and x < (c + 1) * w / cols + 1e-9
    else:
        assert c == cols - 1
    if y < h:
        assert r * h / rows <= y * (1 + 1e-12) + 1e-9 and y < (r + 1) * h / rows + 1e-9
    else:
        assert r == rows - 1
