"""The navigation grid's occupancy from an obstacle mask (docs/interfaces.md §2).

The mask rule, the same for a mask file and for the ``planner/mask`` topic: a pixel is an
obstacle when its colour is non-zero (any colour channel) AND it is opaque. Alpha is
transparency: a pixel whose alpha is below half of full scale (8-bit: < 128, 16-bit: < 32768,
float: < 0.5) is free whatever its colour. How the channels of an array are read
(:func:`obstacle_pixels`): H x W or H x W x 1 grey; H x W x 2 grey + alpha; H x W x 3 colour;
H x W x 4 colour + alpha (the 4th channel, as BGRA and RGBA both have it). 8-bit, 16-bit,
bool and float arrays all work.
"""

from typing import Optional, Tuple

import numpy as np


def cell_bounds(size: int, cells: int) -> np.ndarray:
    """Pixel edges of ``cells`` bands over ``size`` pixels: band i is [edges[i], edges[i+1]).

    Edges are round(i*size/cells) (Python's round, half to even, as the paper's code does).
    """
    return np.array([int(round(i * size / cells)) for i in range(cells + 1)], dtype=np.int64)


def build_occupancy(mask: Optional[np.ndarray], rows: int, cols: int,
                    shape: Optional[tuple] = None) -> np.ndarray:
    """uint8 (rows, cols) grid: 1 where any obstacle pixel of the mask lies in the cell, else 0.

    ``mask`` is an H x W (or H x W x C) array the size of the frame, read by the mask rule
    (:func:`obstacle_pixels`: a 4-channel array's 4th channel and a 2-channel array's 2nd are
    alpha); ``None`` means no obstacles, and then ``shape`` is not needed. A cell with no pixels
    (grid finer than the frame) is free.
    """
    if mask is None:
        return np.zeros((rows, cols), dtype=np.uint8)
    obstacles = obstacle_pixels(mask)
    height, width = obstacles.shape
    ys = cell_bounds(height, rows)
    xs = cell_bounds(width, cols)
    band_rows = _any_per_band(obstacles, ys)                     # (rows, W)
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


def alpha_opaque(alpha: np.ndarray) -> np.ndarray:
    """bool array: where an alpha channel counts as opaque (at least half of full scale:
    8-bit >= 128, 16-bit >= 32768, any other integer type likewise, float >= 0.5, bool True)."""
    alpha = np.asarray(alpha)
    if alpha.dtype == np.bool_:
        return alpha.copy()
    if np.issubdtype(alpha.dtype, np.integer):
        half = (int(np.iinfo(alpha.dtype).max) + 1) // 2
        return alpha >= half
    if np.issubdtype(alpha.dtype, np.floating):
        return alpha >= 0.5
    raise ValueError("mask alpha of unsupported type %s" % alpha.dtype)


def obstacle_pixels(mask: np.ndarray) -> np.ndarray:
    """bool H x W array, True where the mask says obstacle: a non-zero colour (any colour
    channel) that is opaque. H x W / H x W x 1: grey; x 2: grey + alpha; x 3: colour;
    x 4: colour + alpha (the last channel). Anything else is a ValueError."""
    mask = np.asarray(mask)
    if mask.dtype.kind not in "biuf":
        raise ValueError("mask of unsupported type %s" % mask.dtype)
    if mask.ndim == 2:
        return mask != 0
    if mask.ndim != 3 or mask.shape[2] not in (1, 2, 3, 4):
        raise ValueError("mask must be H x W or H x W x 1..4, got shape %r" % (mask.shape,))
    channels = mask.shape[2]
    if channels in (2, 4):
        colour, alpha = mask[:, :, :channels - 1], mask[:, :, channels - 1]
        return (colour != 0).any(axis=2) & alpha_opaque(alpha)
    return (mask != 0).any(axis=2)


def fit_mask(mask: Optional[np.ndarray], width: int, height: int,
             resize: bool) -> Tuple[Optional[np.ndarray], Optional[str]]:
    """(obstacles, problem) for frames of width x height: ``obstacles`` the bool H x W
    obstacle pixels of ``mask`` (None for no mask), and ``problem`` None, or a sentence when
    the mask is of another size and ``resize`` is false -- then ``obstacles`` is None and the
    caller must not plan the frame as free (see :func:`occupancy_for_frame`). With ``resize``,
    a mask of another size is scaled to the frame, nearest neighbour (after the mask rule, so
    alpha never blends into colour)."""
    if mask is None:
        return None, None
    obstacles = obstacle_pixels(mask)
    if obstacles.shape == (height, width):
        return obstacles, None
    if not resize:
        return None, ("mask is %dx%d but the frame is %dx%d"
                      % (obstacles.shape[1], obstacles.shape[0], width, height))
    import cv2
    scaled = cv2.resize(obstacles.astype(np.uint8), (int(width), int(height)),
                        interpolation=cv2.INTER_NEAREST)
    return scaled != 0, None


def occupancy_for_frame(mask: Optional[np.ndarray], width: int, height: int, rows: int,
                        cols: int, resize: bool) -> Tuple[np.ndarray, Optional[str]]:
    """(occupancy, problem): the grid of ``mask`` for a frame of width x height. It fails
    closed: a mask of another size without ``resize`` gives a grid that is all occupied (only
    the start and goal cells, which A* always enters, stay usable) and the problem, never
    an all-free grid. No mask: all free."""
    obstacles, problem = fit_mask(mask, width, height, resize)
    if problem is not None:
        return np.ones((rows, cols), dtype=np.uint8), problem
    return build_occupancy(obstacles, rows, cols), None
