"""rescue_vslam: monocular visual SLAM, person detection and rescue planning.

The library is ROS-free (numpy, OpenCV, matplotlib); the ROS nodes in ``scripts/`` are thin
wrappers around it.
"""

__version__ = "0.1.0"
