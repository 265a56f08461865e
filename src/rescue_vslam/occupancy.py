"""The navigation grid's occupancy from an obstacle mask (DESIGN §2)."""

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
    band_rows = _any_per_band(mask != 0, ys, axis=0)
    return _any_per_band(band_rows, xs, axis=1).astype(np.uint8)


def _any_per_band(values: np.ndarray, edges: np.ndarray, axis: int) -> np.ndarray:
    """Logical OR over each band [edges[i], edges[i+1]) along ``axis``; empty bands are False.

    np.logical_or.reduceat does the work in one pass; it returns the single element at a
    repeated edge and rejects an edge equal to the length, so those (empty) bands are
    zeroed afterwards.
    """
    size = values.shape[axis]
    starts = np.minimum(edges[:-1], size - 1)
    out = np.logical_or.reduceat(values, starts, axis=axis)
    empty = edges[1:] <= edges[:-1]
    if empty.any():
        index = [slice(None)] * values.ndim
        index[axis] = empty
        out[tuple(index)] = False
    return out
