"""Pictures: the overlays on the camera frame, the cost-field plots, the SLAM top view."""
