"""mission_map.png: the mission seen from above, for an operator at a glance: the map points
standing above the floor (grey: walls and objects), the camera's trajectory (start and end
marked), and every survivor as a disc with its id and best confidence (red: moving). The
x-z plane of the trajectory's frame is the floor (x right, z forward, so "up" on the picture
is the first camera's forward); metres when the mission is metric."""

import io
from typing import Sequence, Tuple

import numpy as np

from rescue_vslam.io.outputs import atomic_write_bytes

MAX_POINTS = 20000


def mission_map_figure(trajectory: Sequence[Tuple[int, float, np.ndarray]], points: np.ndarray,
                       survivors: Sequence, metric: bool = True):
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(8, 8), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    unit = "m" if metric else "map units"
    xyz = np.array([T[:3, 3] for _, _, T in trajectory]).reshape(-1, 3)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts):
        if len(pts) > MAX_POINTS:
            pts = pts[np.random.default_rng(0).choice(len(pts), MAX_POINTS, replace=False)]
        # keep the map near the walk (far outliers would shrink the picture to a dot)
        if len(xyz):
            lo, hi = xyz.min(axis=0), xyz.max(axis=0)
            span = max(float(np.max(hi - lo)), 1.0)
            near = np.all((pts >= lo - span) & (pts <= hi + span), axis=1)
            pts = pts[near]
        ax.scatter(pts[:, 0], pts[:, 2], s=1, c="0.6", alpha=0.5, linewidths=0,
                   label="map points")
    if len(xyz):
        ax.plot(xyz[:, 0], xyz[:, 2], "-", c="tab:blue", lw=2, label="robot")
        ax.plot(xyz[0, 0], xyz[0, 2], "o", c="tab:green", ms=9, label="start")
        ax.plot(xyz[-1, 0], xyz[-1, 2], "s", c="tab:blue", ms=9, label="now")
    for s in survivors:
        colour = "tab:red" if s.moving else "tab:orange"
        ax.plot(s.position[0], s.position[2], "o", ms=16, c=colour, mec="k", alpha=0.85)
        ax.annotate("%d" % s.id, (s.position[0], s.position[2]), ha="center", va="center",
                    fontsize=9, weight="bold")
        ax.annotate("  #%d %.2f%s" % (s.id, s.best_confidence, " moving" if s.moving else ""),
                    (s.position[0], s.position[2]), xytext=(10, 8), textcoords="offset points",
                    fontsize=9)
    if survivors:
        ax.plot([], [], "o", c="tab:orange", mec="k", ms=10, label="survivor (id)")
        if any(s.moving for s in survivors):
            ax.plot([], [], "o", c="tab:red", mec="k", ms=10, label="survivor, moving")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (%s, right)" % unit)
    ax.set_ylabel("z (%s, forward)" % unit)
    ax.set_title("Mission map: %d survivor(s)" % len(survivors))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig


def save_mission_map(path: str, trajectory, points, survivors, metric: bool = True) -> None:
    fig = mission_map_figure(trajectory, points, survivors, metric)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(path, buffer.getvalue())
