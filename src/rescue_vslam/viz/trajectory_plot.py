"""Top view (x-z plane, the camera's ground plane) of the trajectory, and of ground truth
aligned by Sim(3) when given, with the position error per frame beside it; matplotlib's Agg
backend, written atomically."""

import io
from typing import Optional, Tuple

import numpy as np

from rescue_vslam.io.outputs import atomic_write_bytes


def plot_top_view(path: str, est_xyz: np.ndarray, gt_xyz: Optional[np.ndarray] = None,
                  keyframes_xyz: Optional[np.ndarray] = None, title: str = "SLAM trajectory",
                  errors: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> None:
    """``errors``: (frame indices, position error in metres) after the alignment."""
    from matplotlib.figure import Figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    with_errors = errors is not None and len(errors[0]) > 0
    fig = Figure(figsize=(11, 5.5) if with_errors else (6, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2 if with_errors else 1, 1)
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
    if with_errors:
        frames, err = errors
        ax2 = fig.add_subplot(1, 2, 2)
        ax2.plot(frames, err, "b.-", lw=1, ms=4, label="position error")
        rmse = float(np.sqrt(np.mean(err ** 2)))
        ax2.axhline(rmse, color="r", ls="--", lw=1, label="ATE RMSE %.3f m" % rmse)
        ax2.set_xlabel("frame")
        ax2.set_ylabel("error after Sim(3) alignment [m]")
        ax2.set_ylim(bottom=0)
        ax2.grid(True, alpha=0.3)
        ax2.legend(loc="upper left", fontsize=8)
        ax2.set_title("position error per frame")
        fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    atomic_write_bytes(path, buffer.getvalue())
