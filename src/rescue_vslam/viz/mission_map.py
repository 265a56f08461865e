"""mission_map.png: the mission seen from above, for an operator at a glance: the map points
standing above the floor (grey: walls and objects), the camera's trajectory (start and end
marked: "now" when the last frame had a pose, else "last pose" with the frames it has been
lost for), and every survivor as a disc with its id and best confidence (red: moving). The
x-z plane of the trajectory's frame is the floor (x right, z forward, so "up" on the picture
is the first camera's forward); metres when the mission is metric."""

import io
from typing import Optional, Sequence, Tuple

import numpy as np

from rescue_vslam.io.outputs import atomic_write_bytes
from rescue_vslam.viz.labels import box_overlap

MAX_POINTS = 20000


def end_label(trajectory: Sequence[Tuple[int, float, np.ndarray]],
              frames: Optional[int] = None) -> Tuple[str, bool]:
    """The legend of the trajectory's end, and whether the robot is there now: "now" when the
    run's last frame (of ``frames``; None: unknown) had a pose, else where it was last seen."""
    if not trajectory or frames is None or trajectory[-1][0] >= frames - 1:
        return "now", True
    last = int(trajectory[-1][0])
    return "last pose (frame %d; lost for the last %d of %d frames)" % (
        last, frames - 1 - last, frames), False


def mission_map_figure(trajectory: Sequence[Tuple[int, float, np.ndarray]], points: np.ndarray,
                       survivors: Sequence, metric: bool = True, frames: Optional[int] = None):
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
        label, here = end_label(trajectory, frames)
        ax.plot(xyz[-1, 0], xyz[-1, 2], "s", c="tab:blue" if here else "white", mec="tab:blue",
                mew=2, ms=9, label=label)
    for s in survivors:
        colour = "tab:red" if s.moving else "tab:orange"
        ax.plot(s.position[0], s.position[2], "o", ms=DISC_PT, c=colour, mec="k", alpha=0.85)
        ax.annotate("%d" % s.id, (s.position[0], s.position[2]), ha="center", va="center",
                    fontsize=9, weight="bold")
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
    place_labels(fig, ax, survivors)
    return fig


DISC_PT = 16            # a survivor's disc, diameter in points
LABEL_FONT_PT = 9
# where a label may go, as offsets of its corner from the disc's centre (points), best first
_DIRECTIONS = ((1, 1), (1, -1), (-1, 1), (-1, -1), (0, 1), (0, -1), (1, 0), (-1, 0))
_RINGS = (12.0, 24.0, 40.0)


def place_labels(fig, ax, survivors) -> list:
    """Each survivor's label ("#id confidence [moving]") beside its disc where it covers no
    other disc and no label already placed: candidate spots around the disc, nearest first,
    each scored by the area it covers (discs, labels, outside the axes); a label pushed away
    from its disc gets a thin leader line. Returns the annotations (their boxes, for tests)."""
    if not survivors:
        return []
    fig.canvas.draw()                       # fixes the limits, so data -> pixels is final
    px = fig.dpi / 72.0
    to_px = ax.transData.transform
    centres = [to_px((s.position[0], s.position[2])) for s in survivors]
    r = 0.5 * DISC_PT * px
    discs = [(c[0] - r, c[1] - r, c[0] + r, c[1] + r) for c in centres]
    frame = ax.get_window_extent()
    renderer = fig.canvas.get_renderer()
    placed, notes = [], []
    for k, s in enumerate(survivors):
        text = "#%d %.2f%s" % (s.id, s.best_confidence, " moving" if s.moving else "")
        probe = ax.text(0, 0, text, fontsize=LABEL_FONT_PT)
        box = probe.get_window_extent(renderer)
        probe.remove()
        w, h = box.width, box.height
        best = None
        for ring in _RINGS:
            for dx, dy in _DIRECTIONS:
                # the label's box with its near corner (or edge midpoint) ``ring`` points away
                ox = dx * ring * px - (w if dx < 0 else (w / 2 if dx == 0 else 0))
                oy = dy * ring * px - (h if dy < 0 else (h / 2 if dy == 0 else 0))
                x0, y0 = centres[k][0] + ox, centres[k][1] + oy
                cand = (x0, y0, x0 + w, y0 + h)
                cost = sum(box_overlap(cand, d) for d in discs) + sum(box_overlap(cand, b)
                                                                   for b in placed)
                inside = box_overlap(cand, (frame.x0, frame.y0, frame.x1, frame.y1))
                cost += 2.0 * (w * h - inside)
                cost += 1e-3 * ring                 # nearer is better among equals
                if best is None or cost < best[0]:
                    best = (cost, cand, ox, oy, ring)
            if best[0] < 1.0:                      # a free spot on this ring
                break
        _, cand, ox, oy, ring = best
        placed.append(cand)
        arrow = dict(arrowstyle="-", lw=0.6, color="0.3") if ring > _RINGS[0] else None
        notes.append(ax.annotate(text, (s.position[0], s.position[2]),
                                 xytext=(ox / px, oy / px), textcoords="offset points",
                                 ha="left", va="bottom", fontsize=LABEL_FONT_PT,
                                 arrowprops=arrow))
    return notes


def save_mission_map(path: str, trajectory, points, survivors, metric: bool = True,
                     frames: Optional[int] = None) -> None:
    fig = mission_map_figure(trajectory, points, survivors, metric, frames)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(path, buffer.getvalue())
