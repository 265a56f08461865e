"""rescue_vslam: monocular visual SLAM, person detection and rescue planning.

The library is ROS-free (numpy, OpenCV, scipy, GTSAM); the ROS layer is the package
``rescue_vslam_ros`` and the nodes in ``scripts/`` are thin wrappers around both.

Sub-packages, by concern: :mod:`params` (the typed configuration), :mod:`detection`,
:mod:`planning` (sectors, occupancy, A*, recommendation), :mod:`slam`, :mod:`io` (frames in,
files out), :mod:`viz`, :mod:`app` (CLI and modes), :mod:`tools`.

The paper's functions keep their stable import path (docs/interfaces.md §8):
``from rescue_vslam import build_occupancy, astar, cost_field, sector_label, grid_cell``.
They are imported on first use, so ``import rescue_vslam.slam`` stays light.
"""

from pkgutil import extend_path

# The generated messages (rescue_vslam.msg) live in the catkin devel or install space, beside
# this source folder: whichever rescue_vslam folder Python finds first, the package spans all
# of them (as catkin's own relay __init__ does), so ``rescue_vslam.msg`` imports however
# rescue_vslam_ros and rescue_vslam are imported, in any order.
__path__ = extend_path(__path__, __name__)

__version__ = "0.1.0"

_STABLE = {
    "build_occupancy": "rescue_vslam.planning.occupancy",
    "astar": "rescue_vslam.planning.astar",
    "cost_field": "rescue_vslam.planning.astar",
    "sector_label": "rescue_vslam.planning.sectors",
    "grid_cell": "rescue_vslam.planning.sectors",
}
__all__ = sorted(_STABLE)


def __getattr__(name):
    module = _STABLE.get(name)
    if module is None:
        raise AttributeError("module 'rescue_vslam' has no attribute %r" % name)
    import importlib
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(list(globals()) + __all__)
