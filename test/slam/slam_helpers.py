"""Helpers for the SLAM tests (a uniquely named module, imported by the tests and conftest)."""

import os

import numpy as np

KITTI = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                      "kitti06_0000_0050"))
BLANK = tuple(range(26, 32))


def pose_from_rotvec(w, t):
    """The 4x4 transform of rotation vector ``w`` (radians) and translation ``t``."""
    from rescue_vslam.slam.geometry import make_T, so3_exp
    return make_T(so3_exp(np.asarray(w, dtype=float)), t)


def run_system(seq, camera, statuses=None, **overrides):
    """Run the SLAM system synchronously over a synthetic sequence; ``statuses``: a list that
    gets the system's status after each frame."""
    from rescue_vslam.slam import SlamSystem, load_params
    values = {"threaded": False}
    values.update(overrides)
    system = SlamSystem(camera, load_params(overrides=values))
    try:
        for i, img in enumerate(seq.images):
            system.process(img, i / 10.0)
            if statuses is not None:
                statuses.append(system.status())
        system.finish()
    finally:
        system.close()
    return system


def trajectory_ate(system, gt_poses):
    from rescue_vslam.slam.evaluation import ate
    traj = system.trajectory()
    idx = [i for i, _, _ in traj]
    est = np.array([T[:3, 3] for _, _, T in traj])
    return ate(est, gt_poses[idx, :3, 3]), idx
