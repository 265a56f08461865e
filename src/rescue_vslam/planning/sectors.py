"""Where a pixel falls on a coarse grid over the frame (docs/interfaces.md §2).

``grid_cell`` is the one mapping; sectors (3x3, labels A1..C3) and navigation cells (30x30)
are the same function with different grid sizes.
"""

import math
from typing import Tuple


def grid_cell(x: float, y: float, width: int, height: int, rows: int, cols: int) -> Tuple[int, int]:
    """(row, col) of pixel (x, y): floor(y*rows/H), floor(x*cols/W), clamped to the grid.

    Points on or past the right / bottom edge land in the last column / row, points left of
    or above the frame in the first.
    """
    if width <= 0 or height <= 0:
        raise ValueError("frame size must be positive, got %rx%r" % (width, height))
    if rows < 1 or cols < 1:
        raise ValueError("grid size must be >= 1, got %rx%r" % (rows, cols))
    row = int(math.floor(y * rows / height))
    col = int(math.floor(x * cols / width))
    return min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)


def row_letters(row: int) -> str:
    """Row name: 0 -> A, 25 -> Z, 26 -> AA (spreadsheet style, for grids taller than 26)."""
    name = ""
    row += 1
    while row > 0:
        row, rem = divmod(row - 1, 26)
        name = chr(ord("A") + rem) + name
    return name


def cell_label(row: int, col: int) -> str:
    """Label of grid cell (row, col): row letter then 1-based column, e.g. (1, 1) -> 'B2'."""
    return "%s%d" % (row_letters(row), col + 1)


def sector_label(x: float, y: float, width: int, height: int, rows: int = 3, cols: int = 3) -> str:
    """Sector label (A1 top-left .. C3 bottom-right on the default 3x3 grid) of pixel (x, y)."""
    return cell_label(*grid_cell(x, y, width, height, rows, cols))
