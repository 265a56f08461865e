"""Plain reference implementations the benchmarks compare against (same moves and rules as
rescue_vslam.planning.astar: 8-connected, sqrt(2) diagonals, no corner cutting)."""

import heapq
import math

import numpy as np

SQRT2 = math.sqrt(2.0)
MOVES = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]


def _neighbours(grid, cell, rows, cols, start, goal):
    r, c = cell

    def free(rr, cc):
        return (rr, cc) == start or (rr, cc) == goal or grid[rr][cc] == 0

    for dr, dc in MOVES:
        rr, cc = r + dr, c + dc
        if not (0 <= rr < rows and 0 <= cc < cols) or not free(rr, cc):
            continue
        if dr and dc and not (free(r, cc) and free(rr, c)):
            continue
        yield (rr, cc), (SQRT2 if dr and dc else 1.0)


def plain_astar(occ, start, goal):
    """Textbook heapq A* with tuple cells and dicts (occupancy as nested lists)."""
    grid = occ.tolist()
    rows, cols = len(grid), len(grid[0])
    start, goal = tuple(start), tuple(goal)
    g = {start: 0.0}
    came = {}
    closed = set()
    heap = [(math.hypot(start[0] - goal[0], start[1] - goal[1]), start)]
    while heap:
        _, cell = heapq.heappop(heap)
        if cell in closed:
            continue
        if cell == goal:
            path = [cell]
            while cell in came:
                cell = came[cell]
                path.append(cell)
            return path[::-1]
        closed.add(cell)
        for nxt, step in _neighbours(grid, cell, rows, cols, start, goal):
            new = g[cell] + step
            if nxt not in closed and new < g.get(nxt, math.inf):
                g[nxt] = new
                came[nxt] = cell
                heapq.heappush(heap, (new + math.hypot(nxt[0] - goal[0], nxt[1] - goal[1]), nxt))
    return None


def plain_cost_field(occ, start):
    """Textbook heapq Dijkstra over the same moves, to completion."""
    grid = occ.tolist()
    rows, cols = len(grid), len(grid[0])
    start = tuple(start)
    dist = np.full((rows, cols), np.inf)
    best = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, cell = heapq.heappop(heap)
        if d > best.get(cell, math.inf):
            continue
        dist[cell] = d
        for nxt, step in _neighbours(grid, cell, rows, cols, start, None):
            new = d + step
            if new < best.get(nxt, math.inf):
                best[nxt] = new
                heapq.heappush(heap, (new, nxt))
    return dist


def networkx_grid(occ):
    """The grid as a networkx graph with the same legal moves (free cells only)."""
    import networkx as nx
    rows, cols = occ.shape
    grid = occ.tolist()
    graph = nx.Graph()
    for r in range(rows):
        for c in range(cols):
            if occ[r, c]:
                continue
            graph.add_node((r, c))
            for (rr, cc), step in _neighbours(grid, (r, c), rows, cols, None, None):
                graph.add_edge((r, c), (rr, cc), weight=step)
    return graph


def networkx_astar(graph, start, goal):
    import networkx as nx
    try:
        return nx.astar_path(graph, tuple(start), tuple(goal),
                             heuristic=lambda a, b: math.hypot(a[0] - b[0], a[1] - b[1]),
                             weight="weight")
    except nx.NetworkXNoPath:
        return None
