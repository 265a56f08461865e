"""Monocular ORB visual SLAM, ROS-free (numpy, OpenCV, GTSAM).

One module per stage: :mod:`camera`, :mod:`features`, :mod:`initialisation`, :mod:`tracking`,
:mod:`keyframes`, :mod:`local_mapping`, :mod:`bundle_adjustment` (and :mod:`background_ba`,
the local BA in a worker process), :mod:`place_recognition`, :mod:`loop_closure`, :mod:`map`,
:mod:`evaluation`; :mod:`geometry` holds the transforms and the one pinhole projection.
:mod:`system` ties them together (:class:`SlamSystem`, the one facade the CLI and the nodes
use; they read it through ``status()``, a :class:`SlamStatus`). Driving a whole sequence and
writing its files is the application's (:mod:`rescue_vslam.app.slam_mode`).
"""

from rescue_vslam.slam.camera import PinholeCamera, load_calibration  # noqa: F401
from rescue_vslam.params.loader import load_params  # noqa: F401
from rescue_vslam.params.schema import SlamParams  # noqa: F401
from rescue_vslam.slam.system import SlamStatus, SlamSystem, TrackingState  # noqa: F401
