"""Camera intrinsics for the nodes: from ``~calibration`` (a file) or a CameraInfo message."""

from rescue_vslam.errors import InputError


def camera_from_info(info, node: str):
    """The library's PinholeCamera of a sensor_msgs/CameraInfo (K, D, size); an InputError
    naming ``node`` when it holds no calibration (K all zeros: camera_node without a
    camera_info YAML)."""
    from rescue_vslam.slam.camera import PinholeCamera   # the SLAM library: only when needed
    K = list(info.K)
    if not K or K[0] <= 0 or K[4] <= 0:
        raise InputError("%s: camera/camera_info has no calibration (K = %r); set "
                         "~calibration or give camera_node a camera_info YAML" % (node, K))
    dist = list(info.D)[:5] if info.D else None
    return PinholeCamera(K[0], K[4], K[2], K[5], info.width or None, info.height or None, dist)
