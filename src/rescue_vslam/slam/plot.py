"""Top view (x-z plane, the camera's ground plane) of the trajectory, and of ground truth
aligned by Sim(3) when given; matplotlib's Agg backend, written atomically."""

import io
from typing import Optional

import numpy as np

from ..outputs import atomic_write_bytes


def plot_top_view(path: str, est_xyz: np.ndarray, gt_xyz: Optional[np.ndarray] = None,
                  keyframes_xyz: Optional[np.ndarray] = None, title: str = "SLAM trajectory"
                  ) -> None:
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    fig = Figure(figsize=(6, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    if gt_xyz is not None and len(gt_xyz):
        ax.plot(gt_xyz[:, 0], gt_xyz[:, 2], "k--", lw=1.5, label="ground truth")
    if len(est_xyz):
        ax.plot(est_xyz[:, 0], est_xyz[:, 2], "b-", lw=1.5,
                label="SLAM (Sim(3)-aligned)" if gt_xyz is not None else "SLAM")
        ax.plot(est_xyz[:1, 0], est_xyz[:1, 2], "go", label="start")
    if keyframes_xyz is not None and len(keyframes_xyz):
        ax.plot(keyframes_xyz[:, 0], keyframes_xyz[:, 2], "r.", ms=5, label="keyframes")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no pose (not initialised)", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_title(title)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(path, buffer.getvalue())
