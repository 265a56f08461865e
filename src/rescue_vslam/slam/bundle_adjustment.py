"""Bundle adjustment: local BA of keyframe poses and points over a window, by
Levenberg-Marquardt on a Huber robust cost, through GTSAM or through the same schedule on the
reduced camera system in numpy (:mod:`schur_ba`, the default: the same optimum, 2-3x faster),
motion-only pose refinement (iteratively reweighted
Gauss-Newton on the 6 pose parameters, Huber, numpy), and a Sim(3) pose graph for loop closure
(GTSAM).

``local_ba_problem`` is plain arrays in, plain arrays out, so it can run in a worker process:
GTSAM's optimiser holds the GIL, and a thread would stall tracking."""

from typing import Dict, List, Tuple

import numpy as np

from rescue_vslam.slam.geometry import inv_T, make_T, nearest_rotation, project, rigid, so3_exp

CHI2_2D = 5.991  # chi2(2, 0.95): an observation beyond it is an outlier


def _gtsam():
    import gtsam  # noqa: WPS433 (imported lazily: the worker process and tests need it only here)
    return gtsam


def local_ba_problem(T_cw: np.ndarray, fixed: np.ndarray, points: np.ndarray, obs_kf: np.ndarray,
                     obs_pt: np.ndarray, obs_uv: np.ndarray, obs_sigma: np.ndarray,
                     K: Tuple[float, float, float, float], huber: float, iterations: int,
                     first_pass: int = 0, min_decrease: float = 1e-3, points_first: bool = True,
                     solver: str = "gtsam") -> Tuple[np.ndarray, np.ndarray, float, float]:
    """Optimise poses (K, 4, 4) world->camera and points (P, 3) with GTSAM (``solver``
    "gtsam") or :func:`schur_ba.schur_ba_problem` ("schur"); fixed poses stay.
    With ``0 < first_pass < iterations``, as ORB-SLAM's local BA: ``first_pass`` iterations
    with every observation, then the rest without those whose error is then beyond
    chi2(2, 0.95) or behind the camera (a point left with under two views keeps all of its
    own). A round ends early once an iteration lowers the cost by less than ``min_decrease``
    of it (GTSAM's relative error tolerance). ``points_first``: the linear systems are solved
    by eliminating every point, then the poses (the Schur order), by sequential Cholesky; else
    by GTSAM's default (COLAMD order, multifrontal Cholesky): the same optimum, in less time.
    Returns poses, points, initial error and final error (over every observation)."""
    if solver == "schur":
        from rescue_vslam.slam.schur_ba import schur_ba_problem  # (it imports this module)
        return schur_ba_problem(T_cw, fixed, points, obs_kf, obs_pt, obs_uv, obs_sigma, K, huber,
                                iterations, first_pass, min_decrease)
    if solver != "gtsam":
        raise ValueError("unknown BA solver %r" % solver)
    gtsam = _gtsam()
    X = gtsam.symbol_shorthand.X
    L = gtsam.symbol_shorthand.L
    cal = gtsam.Cal3_S2(K[0], K[1], 0.0, K[2], K[3])
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    fixed_noise = gtsam.noiseModel.Isotropic.Sigma(6, 1e-6)
    for i in range(len(T_cw)):
        pose = gtsam.Pose3(inv_T(rigid(T_cw[i])))
        values.insert(X(i), pose)
        if fixed[i]:
            # a tight prior, not NonlinearEquality: the latter makes LM several times slower
            graph.add(gtsam.PriorFactorPose3(X(i), pose, fixed_noise))
    for j in range(len(points)):
        values.insert(L(j), points[j])
    huber_m = gtsam.noiseModel.mEstimator.Huber.Create(huber)
    sigmas, sigma_index = np.unique(np.asarray(obs_sigma, dtype=np.float64), return_inverse=True)
    models = [gtsam.noiseModel.Robust.Create(huber_m, gtsam.noiseModel.Isotropic.Sigma(2, float(s)))
              for s in sigmas]
    # GTSAM symbols are the letter in the top byte plus the index: keys made in one go
    pose_keys = (X(0) + np.asarray(obs_kf, dtype=np.int64)).tolist()
    point_keys = (L(0) + np.asarray(obs_pt, dtype=np.int64)).tolist()
    factor = gtsam.GenericProjectionFactorCal3_S2
    for uv, m, xk, lk in zip(np.asarray(obs_uv, dtype=np.float64), sigma_index.tolist(),
                             pose_keys, point_keys):
        graph.add(factor(uv, models[m], xk, lk, cal))
    e0 = graph.error(values)
    order = points_first_ordering(gtsam, len(points), len(T_cw)) if points_first else None
    if 0 < first_pass < iterations:
        result = _levenberg_marquardt(gtsam, graph, values, first_pass, min_decrease, order)
        poses, pts = _poses_and_points(gtsam, result, len(T_cw), len(points))
        e2, z = reprojection_chi2(poses, pts, obs_kf, obs_pt, obs_uv, obs_sigma, K)
        keep = second_round_observations(e2, z, obs_pt, len(points))
        inliers = graph
        if not keep.all():
            inliers = gtsam.NonlinearFactorGraph()
            n_priors = int(np.count_nonzero(fixed))  # the priors come first in ``graph``
            for k in list(range(n_priors)) + (n_priors + np.flatnonzero(keep)).tolist():
                inliers.add(graph.at(k))
        result = _levenberg_marquardt(gtsam, inliers, result, iterations - first_pass, min_decrease,
                                      order)
    else:
        result = _levenberg_marquardt(gtsam, graph, values, iterations, min_decrease, order)
    e1 = graph.error(result)
    poses, pts = _poses_and_points(gtsam, result, len(T_cw), len(points))
    return poses, pts, e0, e1


def _levenberg_marquardt(gtsam, graph, values, iterations: int, min_decrease: float,
                         ordering=None):
    """GTSAM's Levenberg-Marquardt; with ``ordering``, that elimination order solved by
    sequential Cholesky."""
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    params.setRelativeErrorTol(min_decrease)
    params.setlambdaInitial(1.0)
    if ordering is not None:
        params.setOrdering(ordering)
        params.setLinearSolverType("SEQUENTIAL_CHOLESKY")
    return gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()


def points_first_ordering(gtsam, n_points: int, n_poses: int):
    """Elimination order for BA: every point L(j), then every pose X(i) (the Schur order)."""
    order = gtsam.Ordering()
    L = gtsam.symbol_shorthand.L
    X = gtsam.symbol_shorthand.X
    for j in range(n_points):
        order.push_back(L(j))
    for i in range(n_poses):
        order.push_back(X(i))
    return order


def _poses_and_points(gtsam, result, n_poses: int, n_points: int
                      ) -> Tuple[np.ndarray, np.ndarray]:
    X = gtsam.symbol_shorthand.X
    L = gtsam.symbol_shorthand.L
    poses = np.array([inv_T(result.atPose3(X(i)).matrix()) for i in range(n_poses)])
    pts = np.array([result.atPoint3(L(j)) for j in range(n_points)]).reshape(-1, 3)
    return poses, pts


def second_round_observations(e2: np.ndarray, z: np.ndarray, obs_pt: np.ndarray,
                              n_points: int) -> np.ndarray:
    """Which observations the second round of a local BA keeps (either solver): those within
    chi2(2, 0.95) (``e2``, whitened squared errors) and in front of their camera (depth
    ``z``), and every observation of a point that would be left with fewer than two."""
    keep = (e2 <= CHI2_2D) & (z > 0)
    keep |= np.bincount(obs_pt[keep], minlength=n_points)[obs_pt] < 2
    return keep


def reprojection_chi2(T_cw: np.ndarray, points: np.ndarray, obs_kf: np.ndarray,
                      obs_pt: np.ndarray, obs_uv: np.ndarray, obs_sigma: np.ndarray,
                      K: Tuple[float, float, float, float]) -> Tuple[np.ndarray, np.ndarray]:
    R = T_cw[obs_kf, :3, :3]
    t = T_cw[obs_kf, :3, 3]
    Xc = np.einsum("nij,nj->ni", R, points[obs_pt]) + t
    d, z = project(Xc, K)
    d -= obs_uv
    d *= d
    e2 = (d[:, 0] + d[:, 1]) / obs_sigma ** 2
    return e2, z


def pose_jacobians(Pc: np.ndarray, iz: np.ndarray, w: np.ndarray, fx: float, fy: float
                    ) -> Tuple[np.ndarray, np.ndarray]:
    """Jacobians (N, 6) of the whitened residuals u, v with respect to a left perturbation of
    the pose (rotation, translation), at camera points Pc (N, 3) with inverse depths iz and
    weights w: [Pc x d, d] with d the derivative by the camera point. Written out column by
    column (d has a zero component): the same numbers as ``np.cross``, without its overhead
    on a few hundred rows."""
    x, y, z = Pc[:, 0], Pc[:, 1], Pc[:, 2]
    du_x = fx * iz * w
    du_z = -fx * x * iz * iz * w
    dv_y = fy * iz * w
    dv_z = -fy * y * iz * iz * w
    Ju = np.empty((len(Pc), 6))
    Ju[:, 0] = y * du_z
    Ju[:, 1] = z * du_x - x * du_z
    Ju[:, 2] = -(y * du_x)
    Ju[:, 3] = du_x
    Ju[:, 4] = 0.0
    Ju[:, 5] = du_z
    Jv = np.empty((len(Pc), 6))
    Jv[:, 0] = y * dv_z - z * dv_y
    Jv[:, 1] = -(x * dv_z)
    Jv[:, 2] = x * dv_y
    Jv[:, 3] = 0.0
    Jv[:, 4] = dv_y
    Jv[:, 5] = dv_z
    return Ju, Jv


def optimise_pose(T0: np.ndarray, X: np.ndarray, uv: np.ndarray, sigma: np.ndarray,
                  K: Tuple[float, float, float, float], huber: float = 2.45, rounds: int = 3,
                  iterations: int = 8) -> Tuple[np.ndarray, np.ndarray]:
    """Motion-only BA: the pose (world->camera) minimising the Huber reprojection error of fixed
    points X (N, 3) observed at ideal pixels uv (N, 2) with scale sigma (N,). Iteratively
    reweighted Gauss-Newton on the 6 pose parameters (a 6x6 solve per step, vectorised over
    the points), then outliers (chi2 > 5.99) are set aside and the inliers refined again, as
    ORB-SLAM's pose optimisation does. Returns the pose and the inlier mask."""
    fx, fy, cx, cy = K
    X = np.asarray(X, dtype=np.float64)
    uv = np.asarray(uv, dtype=np.float64)
    inv_sigma = 1.0 / np.asarray(sigma, dtype=np.float64)
    inlier = np.ones(len(X), dtype=bool)
    R, t = nearest_rotation(T0[:3, :3]), T0[:3, 3].copy()
    huber2 = huber * huber
    for _ in range(rounds):
        idx = np.flatnonzero(inlier)
        if len(idx) < 6:
            break
        Xi, uvi, wi = X[idx], uv[idx], inv_sigma[idx]
        for _ in range(iterations):
            Pc = Xi @ R.T + t
            z = np.maximum(Pc[:, 2], 1e-6)
            iz = 1.0 / z
            # the projection through the inverse depth the Jacobians need as well: one
            # division for both (geometry.project here costs a third more per iteration)
            ru = (fx * Pc[:, 0] * iz + cx - uvi[:, 0]) * wi
            rv = (fy * Pc[:, 1] * iz + cy - uvi[:, 1]) * wi
            e2 = ru * ru + rv * rv
            w = np.where(e2 <= huber2, 1.0, huber / np.sqrt(np.maximum(e2, 1e-12)))
            Ju, Jv = pose_jacobians(Pc, iz, wi, fx, fy)
            H = (Ju * w[:, None]).T @ Ju + (Jv * w[:, None]).T @ Jv
            g = (Ju * (w * ru)[:, None]).sum(axis=0) + (Jv * (w * rv)[:, None]).sum(axis=0)
            H[np.diag_indices(6)] += 1e-9 + 1e-6 * np.diag(H)
            try:
                step = -np.linalg.solve(H, g)
            except np.linalg.LinAlgError:
                break
            Rx = so3_exp(step[:3])
            R, t = Rx @ R, Rx @ t + step[3:]
            if np.abs(step).max() < 1e-7:
                break
        d, z = project(X @ R.T + t, K, min_depth=1e-6)
        d -= uv
        d *= d
        e2 = (d[:, 0] + d[:, 1]) * inv_sigma ** 2
        inlier = (e2 < CHI2_2D) & (z > 0)
    return make_T(nearest_rotation(R), t), inlier


# ---------------- Sim(3) pose graph ----------------

def sim3_matrix(s: float, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    S = np.eye(4)
    S[:3, :3] = s * R
    S[:3, 3] = t
    return S


def sim3_parts(S: np.ndarray) -> Tuple[float, np.ndarray, np.ndarray]:
    s = float(np.cbrt(np.linalg.det(S[:3, :3])))
    return s, S[:3, :3] / s, S[:3, 3].copy()


def optimise_pose_graph(S_wc: Dict[int, np.ndarray], edges: List[Tuple[int, int, np.ndarray, float]],
                        fixed: List[int], iterations: int = 20) -> Dict[int, np.ndarray]:
    """Sim(3) pose graph: nodes camera->world similarity (4x4, scale in the rotation block),
    edges (i, j, S_ij = S_wc_i^-1 S_wc_j measured, weight). Returns optimised nodes."""
    gtsam = _gtsam()
    values = gtsam.Values()
    graph = gtsam.NonlinearFactorGraph()
    keys = {k: i for i, k in enumerate(sorted(S_wc))}

    def to_g(S):
        s, R, t = sim3_parts(S)
        return gtsam.Similarity3(gtsam.Rot3(R), np.asarray(t, dtype=np.float64), s)

    for k, i in keys.items():
        values.insert(i, to_g(S_wc[k]))
    for k in fixed:
        graph.add(gtsam.NonlinearEqualitySimilarity3(keys[k], to_g(S_wc[k])))
    for i, j, S_ij, w in edges:
        noise = gtsam.noiseModel.Isotropic.Sigma(7, 1.0 / np.sqrt(max(w, 1e-6)))
        graph.add(gtsam.BetweenFactorSimilarity3(keys[i], keys[j], to_g(S_ij), noise))
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(iterations)
    result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
    out = {}
    for k, i in keys.items():
        out[k] = np.asarray(result.atSimilarity3(i).matrix())
    return out
