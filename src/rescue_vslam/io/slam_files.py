"""Atomic export of trajectories (TUM format) and map points (PLY)."""

from typing import Iterable, Tuple

import numpy as np

from rescue_vslam.io.outputs import atomic_write_bytes
from rescue_vslam.slam.geometry import rotation_to_quaternion


def atomic_write(path: str, text: str) -> None:
    """Write ``text`` to a temp file beside ``path``, then rename it into place."""
    atomic_write_bytes(path, text.encode())


def tum_text(poses: Iterable[Tuple[int, float, np.ndarray]]) -> str:
    """``timestamp tx ty tz qx qy qz qw`` per pose (camera-to-world)."""
    lines = []
    for _, t, T in poses:
        q = rotation_to_quaternion(T[:3, :3])
        p = T[:3, 3]
        lines.append("%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f"
                     % (t, p[0], p[1], p[2], q[0], q[1], q[2], q[3]))
    return "\n".join(lines) + ("\n" if lines else "")


def ply_text(points: np.ndarray) -> str:
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    header = ("ply\nformat ascii 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
              "property float z\nend_header\n" % len(pts))
    body = "".join("%.6f %.6f %.6f\n" % tuple(p) for p in pts)
    return header + body


def read_ply_points(path: str) -> np.ndarray:
    with open(path, "r") as handle:
        lines = handle.read().splitlines()
    end = lines.index("end_header")
    n = int([ln for ln in lines if ln.startswith("element vertex")][0].split()[2])
    if n == 0:
        return np.zeros((0, 3))
    return np.array([[float(v) for v in ln.split()] for ln in lines[end + 1: end + 1 + n]])
