"""The Dijkstra cost field drawn as a 2-D heatmap and a 3-D surface (matplotlib, Agg canvas:
no display needed, no global backend switched). Unreachable cells and obstacles are shown as
such (grey / holes), never as a huge number."""

import copy
import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)

from rescue_vslam.io.outputs import atomic_write_bytes

UNREACHABLE_COLOUR = "#b0b0b0"


def _save(fig: Figure, path: str) -> None:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    atomic_write_bytes(path, buffer.getvalue())


def _path_arrays(plan):
    path = plan.target_path
    if not path:
        return None
    cells = np.array(path)
    return cells[:, 0], cells[:, 1]


def cost_heatmap_figure(plan, title: str = "") -> Figure:
    field = plan.ensure_cost_field()
    fig = Figure(figsize=(7.5, 6.2))
    ax = fig.add_subplot(1, 1, 1)
    masked = np.ma.masked_invalid(np.where(np.isinf(field), np.nan, field))
    cmap = _viridis_with_bad()
    image = ax.imshow(masked, cmap=cmap, origin="upper", interpolation="nearest")
    fig.colorbar(image, ax=ax, label="path cost from START (cells)")
    path = _path_arrays(plan)
    if path is not None:
        ax.plot(path[1], path[0], color="red", linewidth=2.5, label="A* path to GOAL")
    sr, sc = plan.start_cell
    ax.plot(sc, sr, marker="o", markersize=12, color="white", markeredgecolor="black",
            linestyle="none", label="START")
    if plan.target is not None:
        gr, gc = plan.target.cell
        ax.plot(gc, gr, marker="*", markersize=18, color="red", markeredgecolor="black",
                linestyle="none", label="GOAL (rank 1)")
    handles, _ = ax.get_legend_handles_labels()
    if np.isinf(field).any():
        handles.append(Patch(facecolor=UNREACHABLE_COLOUR, label="obstacle / unreachable"))
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.85)
    ax.set_xlabel("navigation column")
    ax.set_ylabel("navigation row")
    ax.set_title("Dijkstra cost field%s" % title)
    fig.tight_layout()
    return fig


def colormap(name: str):
    """A matplotlib colormap by name, on matplotlib 3.1 (Ubuntu 20.04) as on newer ones."""
    try:
        from matplotlib import colormaps
        return colormaps[name]
    except ImportError:  # matplotlib < 3.5
        from matplotlib import cm
        return cm.get_cmap(name)


def _viridis_with_bad():
    cmap = copy.copy(colormap("viridis"))
    cmap.set_bad(UNREACHABLE_COLOUR)
    return cmap


def cost_surface_figure(plan, title: str = "") -> Figure:
    field = plan.ensure_cost_field()
    fig = Figure(figsize=(8.5, 6.5))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    if hasattr(ax, "computed_zorder"):  # matplotlib >= 3.5: draw the path over the surface
        ax.computed_zorder = False
    rows, cols = field.shape
    cc, rr = np.meshgrid(np.arange(cols), np.arange(rows))
    unreachable = np.isinf(field)
    surface = np.where(unreachable, np.nan, field)
    top = float(np.nanmax(surface)) if np.isfinite(surface).any() else 1.0
    mappable = ax.plot_surface(cc, rr, surface, cmap="viridis", vmin=0, vmax=max(top, 1e-9),
                               linewidth=0, antialiased=True, alpha=0.8, zorder=1)
    fig.colorbar(mappable, ax=ax, shrink=0.6, label="path cost (cells)")
    if unreachable.any():
        ax.scatter(cc[unreachable], rr[unreachable], np.zeros(unreachable.sum()),
                   color=UNREACHABLE_COLOUR, marker="s", s=6, label="obstacle / unreachable (hole)")
    path = _path_arrays(plan)
    if path is not None:
        ax.plot(path[1], path[0], field[path[0], path[1]] + 0.02 * top, color="red", linewidth=3,
                label="A* path", zorder=5)
    sr, sc = plan.start_cell
    ax.scatter([sc], [sr], [0.0], color="white", edgecolor="black", s=80, label="START",
               depthshade=False, zorder=6)
    if plan.target is not None:
        gr, gc = plan.target.cell
        z = field[gr, gc] if np.isfinite(field[gr, gc]) else 0.0
        ax.scatter([gc], [gr], [z], color="red", marker="*", s=220, edgecolor="black",
                   label="GOAL", depthshade=False, zorder=6)
    ax.set_xlabel("column")
    ax.set_ylabel("row")
    ax.set_zlabel("cost")
    ax.invert_yaxis()
    ax.view_init(elev=35, azim=-60)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Cost-field surface%s" % title)
    fig.tight_layout()
    return fig


def save_cost_heatmap(path: str, plan, title: str = "") -> None:
    _save(cost_heatmap_figure(plan, title), path)


def save_cost_surface(path: str, plan, title: str = "") -> None:
    _save(cost_surface_figure(plan, title), path)
