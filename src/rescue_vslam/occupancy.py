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
    nonzero = (mask != 0).astype(np.int64)
    # Summed-area table: any-non-zero per cell in O(H*W + rows*cols), without a Python loop.
    table = np.zeros((height + 1, width + 1), dtype=np.int64)
    table[1:, 1:] = nonzero.cumsum(axis=0).cumsum(axis=1)
    ys = cell_bounds(height, rows)
    xs = cell_bounds(width, cols)
    counts = (table[ys[1:]][:, xs[1:]] - table[ys[:-1]][:, xs[1:]]
              - table[ys[1:]][:, xs[:-1]] + table[ys[:-1]][:, xs[:-1]])
    return (counts > 0).astype(np.uint8)
