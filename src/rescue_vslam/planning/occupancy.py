"""The navigation grid's occupancy from an obstacle mask (docs/interfaces.md §2)."""

from typing import Optional

import numpy as np


def cell_bounds(size: int, cells: int) -> np.ndarray:
    """Pixel edges of ``cells`` bands over ``size`` pixels: band i is [edges[i], edges[i+1]).

    Edges are round(i*size/cells) (Python's round, half to even, as the paper's code does).
    """
    return np.array([int(round(i * size / cells)) for i in range(cells + 1)], dtype=np.int64)


def build_occupancy(mask: Optional[np.ndarray], rows: int, cols: int,
                    shape: Optional[tuple] = None) -> np.ndarray:
    """uint8 (rows, cols) grid: 1 where any mask pixel in the cell is non-zero, else 0.

    ``mask`` is a 2-D (or H x W x C) array the size of the frame; ``None`` means no obstacles,
    and then ``shape`` is not needed. A cell with no pixels (grid finer than the frame) is free.
    """
    if mask is None:
        return np.zeros((rows, cols), dtype=np.uint8)
    mask = np.asarray(mask)
    if mask.ndim == 3:
        mask = mask.any(axis=2)
    if mask.ndim != 2:
        raise ValueError("mask must be 2-D, got shape %r" % (mask.shape,))
    height, width = mask.shape
    ys = cell_bounds(height, rows)
    xs = cell_bounds(width, cols)
    band_rows = _any_per_band(mask != 0, ys)                     # (rows, W)
    cells = _any_per_band(np.ascontiguousarray(band_rows.T), xs)  # (cols, rows)
    return cells.T.astype(np.uint8)


def _any_per_band(values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Logical OR over the row bands [edges[i], edges[i+1]) of a 2-D array; empty bands are
    False. One ``any`` per band over contiguous rows: several times faster than
    ufunc.reduceat on a 768x576 frame, and empty bands need no special case."""
    out = np.zeros((len(edges) - 1, values.shape[1]), dtype=bool)
    for band, (lo, hi) in enumerate(zip(edges[:-1], edges[1:])):
        if hi > lo:
            out[band] = values[lo:hi].any(axis=0)
    return out
