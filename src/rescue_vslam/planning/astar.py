"""Grid path planning on the navigation occupancy grid (docs/interfaces.md §2).

Moves are 8-connected: straight steps cost 1, diagonal steps sqrt(2), and a diagonal step may
not cut the corner of an occupied cell. The start and goal cells are always enterable.
``astar`` (the paper's A*: min-heap on f = g + h, Euclidean h, visited set, came-from map) and
``cost_field`` (Dijkstra from the start, run to completion) use exactly these moves, so the
A* path cost equals the cost field at the goal.

The A* works on a flat, padded copy of the grid (a one-cell blocked border, so no bounds
checks) with neighbour offsets computed once per grid width.
"""

import math
from functools import lru_cache
from heapq import heappop, heappush
from typing import List, Optional, Sequence, Tuple

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

Cell = Tuple[int, int]
SQRT2 = math.sqrt(2.0)


def _check_cell(occ: np.ndarray, cell: Sequence[int], name: str) -> Cell:
    rows, cols = occ.shape
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < rows and 0 <= c < cols):
        raise ValueError("%s cell %r outside the %dx%d grid" % (name, (r, c), rows, cols))
    return r, c


def _as_grid(occ) -> np.ndarray:
    occ = np.asarray(occ)
    if occ.ndim != 2 or occ.size == 0:
        raise ValueError("occupancy grid must be a non-empty 2-D array, got shape %r" % (occ.shape,))
    return occ


@lru_cache(maxsize=64)
def _moves(width: int) -> Tuple[tuple, tuple]:
    """Flat offsets on a padded grid of row length ``width``: straight moves, and diagonal
    moves with the two side cells whose corners they would cut."""
    straight = (1, -1, width, -width)
    diagonal = tuple((dr * width + dc, dr * width, dc)
                     for dr in (1, -1) for dc in (1, -1))
    return straight, diagonal


def _padded_blocked(occ: np.ndarray, free_cells: Sequence[Cell]) -> bytearray:
    """Flat bytearray over the grid with a blocked one-cell border; 1 = blocked."""
    padded = np.ones((occ.shape[0] + 2, occ.shape[1] + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = occ != 0
    for r, c in free_cells:
        padded[r + 1, c + 1] = 0
    return bytearray(padded.tobytes())


def astar(occ, start: Sequence[int], goal: Sequence[int]) -> Optional[List[Cell]]:
    """Shortest 8-connected path from ``start`` to ``goal`` as (row, col) cells, both
    inclusive, or ``None`` when the goal cannot be reached."""
    occ = _as_grid(occ)
    start = _check_cell(occ, start, "start")
    goal = _check_cell(occ, goal, "goal")
    if start == goal:
        return [start]
    rows, cols = occ.shape
    width = cols + 2
    blocked = _padded_blocked(occ, (start, goal))
    straight, diagonal = _moves(width)
    source = (start[0] + 1) * width + start[1] + 1
    target = (goal[0] + 1) * width + goal[1] + 1
    goal_r, goal_c = goal[0] + 1, goal[1] + 1
    size = len(blocked)
    inf = math.inf
    g = [inf] * size
    came_from = [-1] * size
    closed = bytearray(size)
    sqrt = math.sqrt
    push, pop = heappush, heappop
    g[source] = 0.0
    heap = [(0.0, source)]
    # No closed-set test on neighbours: with a consistent heuristic (Euclidean is, for these
    # moves) a closed cell already has its best g, so ``g_new < g[nxt]`` fails for it anyway.
    while heap:
        _, node = pop(heap)
        if closed[node]:
            continue
        if node == target:
            break
        closed[node] = 1
        g_node = g[node]
        g_straight = g_node + 1.0
        g_diagonal = g_node + SQRT2
        for step in straight:
            nxt = node + step
            if g_straight < g[nxt] and not blocked[nxt]:
                g[nxt] = g_straight
                came_from[nxt] = node
                dr = nxt // width - goal_r
                dc = nxt % width - goal_c
                push(heap, (g_straight + sqrt(dr * dr + dc * dc), nxt))
        for step, side_a, side_b in diagonal:
            nxt = node + step
            if (g_diagonal < g[nxt] and not blocked[nxt] and not blocked[node + side_a]
                    and not blocked[node + side_b]):
                g[nxt] = g_diagonal
                came_from[nxt] = node
                dr = nxt // width - goal_r
                dc = nxt % width - goal_c
                push(heap, (g_diagonal + sqrt(dr * dr + dc * dc), nxt))
    if came_from[target] < 0:
        return None
    path = []
    node = target
    while node != source:
        path.append(divmod(node, width))
        node = came_from[node]
    path.append(divmod(source, width))
    path.reverse()
    return [(r - 1, c - 1) for r, c in path]


def path_cost(path: Sequence[Cell]) -> float:
    """Length of a cell path in cells: 1 per straight step, sqrt(2) per diagonal step."""
    total = 0.0
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        total += SQRT2 if (r0 != r1 and c0 != c1) else 1.0
    return total


def _grid_graph(occ: np.ndarray, start: Cell) -> csr_matrix:
    """Sparse directed graph of the legal moves between enterable cells (start enterable)."""
    rows, cols = occ.shape
    free = occ == 0
    free[start] = True
    index = np.arange(rows * cols).reshape(rows, cols)
    empty = np.zeros(0, dtype=np.int64)
    sources, targets, weights = [empty], [empty], [np.zeros(0)]
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            # cells (r, c) with (r+dr, c+dc) inside the grid
            r0, r1 = max(0, -dr), rows - max(0, dr)
            c0, c1 = max(0, -dc), cols - max(0, dc)
            if r0 >= r1 or c0 >= c1:
                continue
            ok = free[r0:r1, c0:c1] & free[r0 + dr:r1 + dr, c0 + dc:c1 + dc]
            if dr != 0 and dc != 0:
                ok &= free[r0 + dr:r1 + dr, c0:c1] & free[r0:r1, c0 + dc:c1 + dc]
            src = index[r0:r1, c0:c1][ok]
            sources.append(src)
            targets.append(src + dr * cols + dc)
            weights.append(np.full(src.size, SQRT2 if (dr and dc) else 1.0))
    src = np.concatenate(sources)
    return csr_matrix((np.concatenate(weights), (src, np.concatenate(targets))),
                      shape=(rows * cols, rows * cols))


def cost_field(occ, start: Sequence[int]) -> np.ndarray:
    """Float (rows, cols) array of shortest path costs from ``start`` to every cell (Dijkstra
    over the same moves as ``astar``); ``inf`` where unreachable and on occupied cells."""
    occ = _as_grid(occ)
    start = _check_cell(occ, start, "start")
    rows, cols = occ.shape
    graph = _grid_graph(occ, start)
    dist = dijkstra(graph, directed=True, indices=start[0] * cols + start[1])
    return dist.reshape(rows, cols)


def reachable_cells(occ, start: Sequence[int]) -> np.ndarray:
    """Bool (rows, cols): the cells ``astar`` from ``start`` can reach, in one labelling pass.

    A diagonal step needs both side cells free, so it can always be replaced by two straight
    steps through a free cell: reachability under these moves is plain 4-connectivity. Free
    cells are reachable when 4-connected to the start (itself always enterable); an occupied
    cell (enterable only as a goal) when one of its 4-neighbours is (a diagonal entry would
    need its two side cells free, and they are 4-neighbours of it).
    """
    occ = _as_grid(occ)
    start = _check_cell(occ, start, "start")
    free = occ == 0
    free[start] = True
    labels, _ = ndimage.label(free)
    region = labels == labels[start]
    grown = ndimage.binary_dilation(region, structure=ndimage.generate_binary_structure(2, 1))
    return region | (~free & grown)
