"""Rigid and similarity transforms, SO(3) exp/log, the pinhole projection, triangulation,
Umeyama alignment."""

from typing import Optional, Tuple

import numpy as np


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3) + skew(w)
    k = skew(w / theta)
    return np.eye(3) + np.sin(theta) * k + (1.0 - np.cos(theta)) * (k @ k)


def so3_log(R: np.ndarray) -> np.ndarray:
    c = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(c))
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if theta < 1e-8:
        return 0.5 * v
    if np.pi - theta < 1e-6:
        # near pi: axis from the symmetric part
        A = (R + np.eye(3)) / 2.0
        axis = A[:, int(np.argmax(np.diag(A)))]
        axis = axis / np.linalg.norm(axis)
        return theta * axis
    return theta / (2.0 * np.sin(theta)) * v


def rotation_angle_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(so3_log(R))))


def motion_per_frame(T_rel: np.ndarray, n_frames: int) -> np.ndarray:
    """The rigid motion that, repeated ``n_frames`` times, gives ``T_rel`` (the constant-velocity
    step over a span of frames): rotation R^(1/n), translation solving
    (I + R_s + ... + R_s^(n-1)) t_s = t."""
    if n_frames < 1:
        raise ValueError("n_frames must be >= 1, got %r" % n_frames)
    R_s = so3_exp(so3_log(T_rel[:3, :3]) / n_frames)
    acc, Rk = np.zeros((3, 3)), np.eye(3)
    for _ in range(n_frames):
        acc += Rk
        Rk = R_s @ Rk
    return make_T(R_s, np.linalg.solve(acc, T_rel[:3, 3]))


def nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation matrix nearest to ``R`` (Frobenius norm; by SVD)."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)) or 1.0)])
    return U @ D @ Vt


def rigid(T: np.ndarray) -> np.ndarray:
    """``T`` with its rotation block replaced by the nearest rotation. Poses chained frame to
    frame (velocity = T_k inv(T_k-1), prediction = velocity T_k) drift off SO(3): ``inv_T``
    inverts a rotation by transposing it, so a rotation block of scale 1 + e gives a velocity of
    scale 1 + 2e, and the error grows geometrically from rounding (1e-16 to 1e-2 in 40 frames
    measured), which moves camera centres by metres while projections stay right."""
    return make_T(nearest_rotation(T[:3, :3]), T[:3, 3])


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t).ravel()
    return T


def inv_T(T: np.ndarray) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    return make_T(R.T, -R.T @ t)


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def camera_centre(T_cw: np.ndarray) -> np.ndarray:
    return -T_cw[:3, :3].T @ T_cw[:3, 3]


def project(points: np.ndarray, K4: Tuple[float, float, float, float],
            T_cw: Optional[np.ndarray] = None, min_depth: Optional[float] = 1e-9
            ) -> Tuple[np.ndarray, np.ndarray]:
    """The pinhole projection K (R X + t), divided by depth, of (N, 3) points: world points
    seen from the pose ``T_cw`` (world -> camera, 4x4), or points already in the camera frame
    when ``T_cw`` is None. ``K4``: (fx, fy, cx, cy). Returns the ideal pixels (N, 2) and the
    depths z (N,). A depth below ``min_depth`` is divided as ``min_depth`` (the caller masks
    those points by z); None divides by z as it is (behind the camera too).

    The one place the projection is written out (but for the Gauss-Newton residual of
    ``bundle_adjustment.optimise_pose``, which goes through the inverse depth its Jacobians
    need), vectorised: a column at a time into one array (cheaper than ``np.c_`` or
    ``np.stack``), the depth bounded by ``np.maximum`` (a third of ``np.where``'s cost)."""
    fx, fy, cx, cy = K4
    Xc = points if T_cw is None else points @ T_cw[:3, :3].T + T_cw[:3, 3]
    z = Xc[:, 2]
    zs = z if min_depth is None else np.maximum(z, min_depth)
    uv = np.empty((len(Xc), 2))
    uv[:, 0] = fx * Xc[:, 0] / zs + cx
    uv[:, 1] = fy * Xc[:, 1] / zs + cy
    return uv, z


def triangulate(P1: np.ndarray, P2: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation, vectorised: P 3x4 in normalised or pixel coords, x (N,2)."""
    n = len(x1)
    A = np.empty((n, 4, 4))
    A[:, 0] = x1[:, 0:1] * P1[2] - P1[0]
    A[:, 1] = x1[:, 1:2] * P1[2] - P1[1]
    A[:, 2] = x2[:, 0:1] * P2[2] - P2[0]
    A[:, 3] = x2[:, 1:2] * P2[2] - P2[1]
    _, _, vt = np.linalg.svd(A)
    X = vt[:, -1, :]
    w = X[:, 3:4]
    w = np.where(np.abs(w) < 1e-12, 1e-12, w)
    return X[:, :3] / w


def parallax_deg(points: np.ndarray, c1: np.ndarray, c2: np.ndarray) -> np.ndarray:
    a = points - c1
    b = points - c2
    cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) + 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def umeyama(src: np.ndarray, dst: np.ndarray, with_scale: bool = True
            ) -> Tuple[float, np.ndarray, np.ndarray]:
    """s, R, t minimising sum |dst - (s R src + t)|^2 (Umeyama 1991). src, dst: (N, 3)."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3 or len(src) < 3:
        raise ValueError("umeyama needs two (N, 3) arrays with N >= 3")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    n = len(src)
    cov = xd.T @ xs / n
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    if with_scale:
        var_s = np.sum(xs ** 2) / n
        s = float(np.trace(np.diag(D) @ S) / var_s) if var_s > 0 else 1.0
    else:
        s = 1.0
    t = mu_d - s * R @ mu_s
    return s, R, t


def rotation_to_quaternion(R: np.ndarray) -> np.ndarray:
    """(qx, qy, qz, qw) with qw >= 0."""
    m = R
    tr = np.trace(m)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        qw, qx = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        qy, qz = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        qw, qx = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        qy, qz = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        qw, qx = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        qy, qz = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        qw, qx = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        qy, qz = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([qx, qy, qz, qw])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def quaternion_to_rotation(q: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
