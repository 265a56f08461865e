"""Monocular ORB visual SLAM, ROS-free (numpy, OpenCV, GTSAM).

One module per stage: :mod:`camera`, :mod:`features`, :mod:`initialisation`, :mod:`tracking`,
:mod:`keyframes`, :mod:`local_mapping`, :mod:`bundle_adjustment`, :mod:`place_recognition`,
:mod:`loop_closure`, :mod:`map`, :mod:`evaluation`, :mod:`export`, :mod:`plot`; :mod:`system`
ties them together and :func:`run_slam` drives a whole sequence for the CLI.
"""

from .camera import PinholeCamera, load_calibration  # noqa: F401
from .params import SlamParams, load_params  # noqa: F401
from .system import SlamSystem, TrackingState  # noqa: F401
from .runner import run_slam  # noqa: F401
