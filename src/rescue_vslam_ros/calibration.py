"""Camera intrinsics for the nodes: from ``~calibration`` (a file) or a CameraInfo message."""

from rescue_vslam.errors import InputError

# what to set when there is no calibration at all (the launch files' args, docs/interfaces.md)
MISSING_HINT = ("set the launch arg camera_info:=YAML (camera_node publishes it; "
                "camera_calibration writes one) or calibration:=FILE (KITTI calib.txt or "
                "camera_info YAML)")


def has_calibration(info) -> bool:
    """Whether a sensor_msgs/CameraInfo holds intrinsics (camera_node without a camera_info
    YAML publishes K all zeros)."""
    K = list(info.K)
    return bool(K) and len(K) == 9 and K[0] > 0 and K[4] > 0


def camera_from_info(info, node: str):
    """The library's PinholeCamera of a sensor_msgs/CameraInfo (K, D, distortion_model,
    size); an InputError naming ``node`` when it holds no calibration (K all zeros:
    camera_node without a camera_info YAML; the message names the launch args to set) or a
    lens model the library cannot model (rescue_vslam.slam.camera.check_distortion)."""
    # the SLAM library: only when needed
    from rescue_vslam.slam.camera import PinholeCamera, check_distortion
    if not has_calibration(info):
        raise InputError("%s: camera/camera_info has no calibration (K = %r): %s"
                         % (node, list(info.K), MISSING_HINT))
    model, dist = check_distortion(info.distortion_model or None, list(info.D),
                                   "%s: camera/camera_info" % node)
    K = list(info.K)
    return PinholeCamera(K[0], K[4], K[2], K[5], info.width or None, info.height or None,
                         dist, model)
