"""The SLAM world and ROS's ``map`` frame (docs/interfaces.md §5, Frames), numpy only.

The SLAM world is the first keyframe's camera in optical axes (x right, y down, z forward);
``map`` is the same world turned to ROS axes (x forward, y left, z up): ``T_map_cam =
OPTICAL_TO_ROS @ T_wc``. The camera's own frame stays optical (the images' frame), so a pose
in ``map`` is that of ``camera_optical``. Files (trajectory_tum.txt, survivors.csv) are in the
SLAM world's axes: :func:`pose_from_map`, :func:`points_from_map` turn back."""

from typing import Sequence, Tuple

import numpy as np


def _quaternions():
    # the SLAM library's conversions, imported when first needed: importing rescue_vslam.slam
    # builds the whole SLAM package, which a node that only needs the axes should not pay for
    # (or fail on)
    from rescue_vslam.slam.geometry import quaternion_to_rotation, rotation_to_quaternion
    return quaternion_to_rotation, rotation_to_quaternion

# optical (x right, y down, z forward) -> ROS body axes (x forward, y left, z up)
OPTICAL_TO_ROS = np.array([[0.0, 0.0, 1.0, 0.0],
                           [-1.0, 0.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0, 0.0],
                           [0.0, 0.0, 0.0, 1.0]])
ROS_TO_OPTICAL = OPTICAL_TO_ROS.T.copy()


def pose_to_map(T_wc: np.ndarray) -> np.ndarray:
    """A camera-to-world pose of the SLAM world as a camera pose in ``map``."""
    return OPTICAL_TO_ROS @ np.asarray(T_wc, dtype=np.float64)


def pose_from_map(T_map_cam: np.ndarray) -> np.ndarray:
    """A camera pose in ``map`` as a camera-to-world pose of the SLAM world."""
    return ROS_TO_OPTICAL @ np.asarray(T_map_cam, dtype=np.float64)


def points_to_map(points: np.ndarray) -> np.ndarray:
    """(N, 3) or (3,) SLAM-world points in ``map``."""
    return np.asarray(points, dtype=np.float64) @ OPTICAL_TO_ROS[:3, :3].T


def points_from_map(points: np.ndarray) -> np.ndarray:
    """(N, 3) or (3,) points of ``map`` in the SLAM world (the trajectory's frame)."""
    return np.asarray(points, dtype=np.float64) @ OPTICAL_TO_ROS[:3, :3]


def pose_matrix(position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """4x4 from a position (x, y, z) and a quaternion (x, y, z, w)."""
    quaternion_to_rotation, _ = _quaternions()
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(np.asarray(quaternion, dtype=np.float64))
    T[:3, 3] = [float(v) for v in position]
    return T


def pose_parts(T: np.ndarray) -> Tuple[Tuple[float, float, float],
                                       Tuple[float, float, float, float]]:
    """(position (x, y, z), quaternion (x, y, z, w)) of a 4x4."""
    _, rotation_to_quaternion = _quaternions()
    T = np.asarray(T, dtype=np.float64)
    q = rotation_to_quaternion(T[:3, :3])
    return (float(T[0, 3]), float(T[1, 3]), float(T[2, 3])), tuple(float(v) for v in q)


def slerp(qa: Sequence[float], qb: Sequence[float], w: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w): ``qa`` at w=0, ``qb`` at 1."""
    a = np.asarray(qa, dtype=np.float64) / np.linalg.norm(qa)
    b = np.asarray(qb, dtype=np.float64) / np.linalg.norm(qb)
    d = float(a @ b)
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + w * (b - a)
        return q / np.linalg.norm(q)
    theta = np.arccos(min(1.0, d))
    return (np.sin((1 - w) * theta) * a + np.sin(w * theta) * b) / np.sin(theta)


def interpolate_pose(Ta: np.ndarray, Tb: np.ndarray, w: float) -> np.ndarray:
    """The pose a share ``w`` (0..1) of the way from ``Ta`` to ``Tb``: position linear,
    rotation by slerp."""
    quaternion_to_rotation, rotation_to_quaternion = _quaternions()
    Ta, Tb = np.asarray(Ta, dtype=np.float64), np.asarray(Tb, dtype=np.float64)
    q = slerp(rotation_to_quaternion(Ta[:3, :3]), rotation_to_quaternion(Tb[:3, :3]), w)
    T = np.eye(4)
    T[:3, :3] = quaternion_to_rotation(q)
    T[:3, 3] = (1 - w) * Ta[:3, 3] + w * Tb[:3, 3]
    return T


def quaternion_between(a: Sequence[float], b: Sequence[float]) -> Tuple[float, float, float,
                                                                          float]:
    """The shortest rotation (x, y, z, w) that turns direction ``a`` into direction ``b``."""
    u = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    v = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    d = float(u @ v)
    if d < -1 + 1e-9:                       # opposite: half a turn about any perpendicular
        axis = np.cross(u, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(u, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return float(axis[0]), float(axis[1]), float(axis[2]), 0.0
    c = np.cross(u, v)
    q = np.array([c[0], c[1], c[2], 1.0 + d])
    q /= np.linalg.norm(q)
    return float(q[0]), float(q[1]), float(q[2]), float(q[3])


# REP-105: map -> odom ---------------------------------------------------------------------

def inverse(T: np.ndarray) -> np.ndarray:
    """The inverse of a rigid 4x4 transform."""
    T = np.asarray(T, dtype=np.float64)
    out = np.eye(4)
    R = T[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def map_to_odom(T_map_cam: np.ndarray, T_odom_cam: np.ndarray) -> np.ndarray:
    """The map -> odom transform that makes map -> odom -> ... -> camera equal SLAM's camera
    pose ``T_map_cam``, given the odometry's own ``T_odom_cam`` (odom -> base -> camera, as
    tf has it at the image's stamp): ``T_map_odom = T_map_cam @ inverse(T_odom_cam)``
    (REP-105: SLAM corrects the odometry's drift and never moves base_link itself)."""
    return np.asarray(T_map_cam, dtype=np.float64) @ inverse(T_odom_cam)

