"""Trajectory evaluation: ATE RMSE after Sim(3) (or SE(3)) Umeyama alignment and RPE, on
trajectories given as timestamps + camera-to-world 4x4 poses; KITTI and TUM file readers."""

import os
from typing import Dict, NamedTuple, Optional, Tuple

import numpy as np

from rescue_vslam.errors import InputError
from rescue_vslam.slam.geometry import quaternion_to_rotation, rotation_angle_deg, umeyama


class AteResult(NamedTuple):
    rmse: float
    mean: float
    median: float
    max: float
    scale: float
    R: np.ndarray
    t: np.ndarray
    n: int

    def align(self, xyz: np.ndarray) -> np.ndarray:
        """Estimated positions (N, 3) moved into the reference frame by the fitted Sim(3)."""
        return self.scale * np.asarray(xyz) @ self.R.T + self.t


def read_kitti_poses(path: str) -> np.ndarray:
    """(N, 4, 4) camera-to-world poses from a KITTI poses.txt (12 numbers per line)."""
    if not os.path.isfile(path):
        raise InputError("ground-truth file not found: %s" % path)
    poses = []
    with open(path, "r") as handle:
        for no, line in enumerate(handle, 1):
            if not line.strip():
                continue
            try:
                vals = [float(v) for v in line.split()]
            except ValueError:
                raise InputError("ground-truth file %s line %d: not numbers" % (path, no))
            if len(vals) != 12:
                raise InputError("ground-truth file %s line %d: needs 12 numbers, got %d"
                                 % (path, no, len(vals)))
            T = np.eye(4)
            T[:3] = np.array(vals).reshape(3, 4)
            poses.append(T)
    if not poses:
        raise InputError("ground-truth file is empty: %s" % path)
    return np.array(poses)


def read_tum(path: str) -> Tuple[np.ndarray, np.ndarray]:
    """timestamps (N,) and camera-to-world poses (N, 4, 4) of a TUM trajectory file."""
    data = np.loadtxt(path, ndmin=2)
    if data.size == 0:
        return np.zeros(0), np.zeros((0, 4, 4))
    poses = np.tile(np.eye(4), (len(data), 1, 1))
    for i, row in enumerate(data):
        poses[i, :3, :3] = quaternion_to_rotation(row[4:8])
        poses[i, :3, 3] = row[1:4]
    return data[:, 0], poses


def associate(t_est: np.ndarray, t_ref: np.ndarray, max_diff: float = 0.01
              ) -> Tuple[np.ndarray, np.ndarray]:
    """Index pairs (i_est, i_ref) of nearest timestamps within ``max_diff``."""
    if len(t_est) == 0 or len(t_ref) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.argsort(t_ref)
    ts = t_ref[order]
    pos = np.clip(np.searchsorted(ts, t_est), 1, len(ts) - 1) if len(ts) > 1 else np.zeros(
        len(t_est), dtype=np.int64)
    if len(ts) > 1:
        left = pos - 1
        choose = np.where(np.abs(ts[left] - t_est) <= np.abs(ts[pos] - t_est), left, pos)
    else:
        choose = pos
    ok = np.abs(ts[choose] - t_est) <= max_diff
    return np.flatnonzero(ok), order[choose[ok]]


def ate(est_xyz: np.ndarray, ref_xyz: np.ndarray, with_scale: bool = True) -> AteResult:
    """ATE of positions est vs ref (already associated), after Umeyama alignment est -> ref."""
    est_xyz = np.asarray(est_xyz, dtype=np.float64)
    ref_xyz = np.asarray(ref_xyz, dtype=np.float64)
    s, R, t = umeyama(est_xyz, ref_xyz, with_scale=with_scale)
    aligned = s * est_xyz @ R.T + t
    err = np.linalg.norm(aligned - ref_xyz, axis=1)
    return AteResult(float(np.sqrt(np.mean(err ** 2))), float(err.mean()), float(np.median(err)),
                     float(err.max()), s, R, t, len(err))


def rpe(est: np.ndarray, ref: np.ndarray, delta: int = 1, scale: float = 1.0
        ) -> Dict[str, float]:
    """Relative pose error over ``delta`` frames (poses camera-to-world, associated);
    translations of est multiplied by ``scale`` (the ATE alignment's) first."""
    n = len(est)
    if n <= delta:
        return {"trans_rmse": float("nan"), "rot_rmse_deg": float("nan"), "pairs": 0}
    te, re = [], []
    for i in range(n - delta):
        Ee = np.linalg.inv(est[i]) @ est[i + delta]
        Er = np.linalg.inv(ref[i]) @ ref[i + delta]
        Ee = Ee.copy()
        Ee[:3, 3] *= scale
        D = np.linalg.inv(Er) @ Ee
        te.append(np.linalg.norm(D[:3, 3]))
        re.append(rotation_angle_deg(D[:3, :3]))
    te, re = np.array(te), np.array(re)
    return {"trans_rmse": float(np.sqrt(np.mean(te ** 2))),
            "rot_rmse_deg": float(np.sqrt(np.mean(re ** 2))), "pairs": int(n - delta)}


def evaluate_against_kitti(traj, gt_poses: np.ndarray, fps: float
                           ) -> Optional[Dict[str, float]]:
    """ATE (Sim(3)) and RPE of a SLAM trajectory [(index, t, T_wc)] against KITTI poses."""
    pairs = [(T, gt_poses[i]) for i, _, T in traj if i < len(gt_poses)]
    if len(pairs) < 3:
        return None
    est = np.array([p[0] for p in pairs])
    ref = np.array([p[1] for p in pairs])
    res = ate(est[:, :3, 3], ref[:, :3, 3], with_scale=True)
    r = rpe(est, ref, 1, res.scale)
    se3 = ate(est[:, :3, 3], ref[:, :3, 3], with_scale=False)
    return {"ate_rmse": res.rmse, "ate_se3_rmse": se3.rmse, "ate_mean": res.mean,
            "ate_max": res.max, "scale": res.scale,
            "rpe_trans_rmse": r["trans_rmse"], "rpe_rot_rmse_deg": r["rot_rmse_deg"],
            "n": res.n}
