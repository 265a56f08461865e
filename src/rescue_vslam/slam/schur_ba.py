"""Bundle adjustment of keyframe poses and points by Levenberg-Marquardt on the reduced
camera system (the Schur complement), vectorised with numpy and scipy.sparse.

The same problem as :func:`bundle_adjustment.local_ba_problem` solves through GTSAM, with
the same cost (the Huber loss of the whitened reprojection errors, GTSAM's
``GenericProjectionFactor`` with a robust noise model, points behind a camera costing a
constant 2·fx), the same Levenberg-Marquardt schedule (lambda from 1, times or over 10,
damping ``lambda·I``, iteratively reweighted), the same stopping rule (an iteration lowering
the cost by less than ``min_decrease`` of it) and the same two rounds with the outliers of the
first left out of the second. What differs: fixed poses are not variables at all (GTSAM pins
them with a tight prior), a pose is perturbed on the left in the camera frame, and each
iteration solves the points out in closed form (3x3 blocks) and then a dense system of the
free poses only, instead of building and eliminating GTSAM's factor graph."""

from typing import Tuple

import numpy as np
import scipy.linalg
import scipy.sparse

from rescue_vslam.slam.bundle_adjustment import pose_jacobians, second_round_observations
from rescue_vslam.slam.geometry import nearest_rotation, skew, so3_exp

LAMBDA_INITIAL = 1.0
LAMBDA_FACTOR = 10.0
LAMBDA_MAX = 1e5
ABSOLUTE_TOL = 1e-5


DENSE_COUPLING_MAX = 4_000_000  # entries of B (6F x 3P) kept dense; beyond, scipy.sparse


class _Problem:
    """The observations of one round (all, or the first round's inliers) and what does not
    change between iterations: where each observation's blocks go."""

    def __init__(self, obs_kf, obs_pt, obs_uv, obs_sigma, free_index, n_points, n_free):
        self.kf = obs_kf
        self.pt = obs_pt
        self.uv = obs_uv
        self.w_sigma = 1.0 / obs_sigma
        self.n_points = n_points
        self.n_free = n_free
        fi = free_index[obs_kf]
        # the observations by free poses, pose by pose (a slice of them per pose)
        free_obs = np.flatnonzero(fi >= 0)
        self.free_obs = free_obs[np.argsort(fi[free_obs], kind="stable")]
        self.fi = fi[self.free_obs]
        bounds = np.searchsorted(self.fi, np.arange(n_free + 1))
        self.segments = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.free_pt = obs_pt[self.free_obs]
        # B (6F x 3P), the pose-point coupling: one 6x3 block per observation by a free pose
        rows = (6 * self.fi[:, None, None] + np.arange(6)[None, :, None]) + np.zeros((1, 1, 3), int)
        cols = (3 * self.free_pt[:, None, None] + np.arange(3)[None, None, :]
                + np.zeros((1, 6, 1), int))
        self.dense = 18 * n_free * n_points <= DENSE_COUPLING_MAX
        if self.dense:
            self.flat = (rows * (3 * n_points) + cols).ravel()
            self.order = None
            self.B = None
        elif rows.size:
            probe = scipy.sparse.csr_matrix(
                (np.arange(1, rows.size + 1, dtype=np.float64), (rows.ravel(), cols.ravel())),
                shape=(6 * n_free, 3 * n_points))
            probe.sort_indices()
            self.order = probe.data.astype(np.int64) - 1
            self.B = probe
        else:
            self.order = np.zeros(0, dtype=np.int64)
            self.B = scipy.sparse.csr_matrix((6 * n_free, 3 * n_points))

    def coupling(self, Hpl: np.ndarray):
        """B from the observations' blocks (N_free, 6, 3)."""
        if self.dense:
            B = np.zeros(18 * self.n_free * self.n_points)
            B[self.flat] = Hpl.ravel()
            return B.reshape(6 * self.n_free, 3 * self.n_points)
        B = self.B.copy()
        B.data = Hpl.reshape(-1)[self.order]
        return B

    def reduced(self, Hpl: np.ndarray, Cinv: np.ndarray):
        """B C^-1 (6F x 3P), C^-1 the points' 3x3 blocks (P, 3, 3): B's pattern, each block
        times its point's inverse."""
        return self.coupling(_batch_matmul(Hpl, Cinv[self.free_pt]))

    def pose_blocks(self, Jpf: np.ndarray, wtf: np.ndarray) -> np.ndarray:
        """The free poses' 6x6 blocks sum(w J^T J) (F, 6, 6), one product per pose."""
        Jw = Jpf * np.sqrt(wtf)[:, None, None]
        A = np.zeros((self.n_free, 6, 6))
        for f, seg in enumerate(self.segments):
            J = Jw[seg].reshape(-1, 6)
            A[f] = J.T @ J
        return A


def _sym3_inverse(C: np.ndarray) -> np.ndarray:
    """Inverses of symmetric 3x3 blocks (P, 3, 3) by cofactors (numpy's batched inverse
    costs several times more); a block too near singular goes to numpy's pseudo-inverse."""
    a, b, c = C[:, 0, 0], C[:, 0, 1], C[:, 0, 2]
    d, e, f = C[:, 1, 1], C[:, 1, 2], C[:, 2, 2]
    out = np.empty_like(C)
    out[:, 0, 0] = d * f - e * e
    out[:, 0, 1] = out[:, 1, 0] = c * e - b * f
    out[:, 0, 2] = out[:, 2, 0] = b * e - c * d
    out[:, 1, 1] = a * f - c * c
    out[:, 1, 2] = out[:, 2, 1] = b * c - a * e
    out[:, 2, 2] = a * d - b * b
    det = a * out[:, 0, 0] + b * out[:, 0, 1] + c * out[:, 0, 2]
    scale = np.abs(C).reshape(len(C), -1).max(axis=1)
    ok = np.abs(det) > 1e-12 * np.maximum(scale, 1e-300) ** 3
    out /= np.where(ok, det, 1.0)[:, None, None]
    if not ok.all():
        out[~ok] = np.linalg.pinv(C[~ok])
    return out


# small batched products written out: numpy's einsum and matmul cost more than the sums
# themselves on blocks of 2x3 or 6x3
def _apply(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M[n] @ v[n] for M (N, a, b), v (N, b)."""
    out = M[:, :, 0] * v[:, 0, None]
    for k in range(1, M.shape[2]):
        out += M[:, :, k] * v[:, k, None]
    return out


def _batch_matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A[n] @ B[n] for A (N, a, k), B (N, k, b)."""
    out = A[:, :, 0, None] * B[:, None, 0, :]
    for k in range(1, A.shape[2]):
        out += A[:, :, k, None] * B[:, None, k, :]
    return out


def _jtwj(Ja: np.ndarray, Jb: np.ndarray, w: np.ndarray) -> np.ndarray:
    """w[n] Ja[n]^T Jb[n] for Ja (N, 2, a), Jb (N, 2, b)."""
    out = Ja[:, 0, :, None] * Jb[:, 0, None, :]
    out += Ja[:, 1, :, None] * Jb[:, 1, None, :]
    out *= w[:, None, None]
    return out


def _jtr(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """J[n]^T r[n] for J (N, 2, a), r (N, 2)."""
    return J[:, 0, :] * r[:, 0, None] + J[:, 1, :] * r[:, 1, None]


def _huber_loss(norm: np.ndarray, k: float) -> np.ndarray:
    return np.where(norm <= k, 0.5 * norm * norm, k * norm - 0.5 * k * k)


def _residuals(R, t, X, prob: _Problem, K, with_jacobians: bool):
    """Whitened residuals (N, 2), their norms and, when asked, the Jacobians by the pose
    (N, 2, 6; left perturbation, rotation first) and by the point (N, 2, 3)."""
    fx, fy, cx, cy = K
    Rk = R[prob.kf]
    Pc = _apply(Rk, X[prob.pt]) + t[prob.kf]
    z = Pc[:, 2]
    behind = z <= 0
    iz = 1.0 / np.where(behind, 1.0, z)
    w = prob.w_sigma
    r = np.empty((len(Pc), 2))
    r[:, 0] = (fx * Pc[:, 0] * iz + cx - prob.uv[:, 0]) * w
    r[:, 1] = (fy * Pc[:, 1] * iz + cy - prob.uv[:, 1]) * w
    if behind.any():
        r[behind] = (2.0 * fx) * w[behind, None]
    norm = np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2)
    if not with_jacobians:
        return r, norm, None, None
    # by a left perturbation (rotation, translation) of the pose, as the motion-only
    # refinement's; the translation columns are d(residual)/d(camera point), whitened
    Jp = np.empty((len(Pc), 2, 6))
    Jp[:, 0], Jp[:, 1] = pose_jacobians(Pc, iz, w, fx, fy)
    Jp[behind] = 0.0
    Jl = _batch_matmul(Jp[:, :, 3:], Rk)
    return r, norm, Jp, Jl


def _cost(R, t, X, prob: _Problem, K, huber: float) -> float:
    _, norm, _, _ = _residuals(R, t, X, prob, K, False)
    return float(_huber_loss(norm, huber).sum())


def _se3_left(w: np.ndarray, v: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """SE(3)'s exponential of (w, v): the rotation and V(w) v. Perturbing T_cw on the left by
    it is GTSAM's Pose3 retraction of T_wc = T_cw^-1 on the right by -(w, v), so both
    solvers take the same steps."""
    theta = float(np.linalg.norm(w))
    Rx = so3_exp(w)
    if theta < 1e-10:
        return Rx, v + 0.5 * np.cross(w, v)
    k = skew(w)
    V = (np.eye(3) + (1.0 - np.cos(theta)) / theta ** 2 * k
         + (theta - np.sin(theta)) / theta ** 3 * (k @ k))
    return Rx, V @ v


def _retract(R, t, X, dp, dl, free):
    R2, t2 = R.copy(), t.copy()
    for i, k in enumerate(np.flatnonzero(free).tolist()):
        Rx, Vv = _se3_left(dp[6 * i: 6 * i + 3], dp[6 * i + 3: 6 * i + 6])
        R2[k] = Rx @ R[k]
        t2[k] = Rx @ t[k] + Vv
    return R2, t2, X + dl.reshape(-1, 3)


def _levenberg_marquardt(R, t, X, prob: _Problem, free, K, huber: float, iterations: int,
                         min_decrease: float):
    n_free, n_points = prob.n_free, prob.n_points
    lam = LAMBDA_INITIAL
    error = _cost(R, t, X, prob, K, huber)
    eye3 = np.eye(3)
    for _ in range(iterations):
        r, norm, Jp, Jl = _residuals(R, t, X, prob, K, True)
        wt = np.where(norm <= huber, 1.0, huber / np.maximum(norm, 1e-12))
        wr = r * wt[:, None]
        # the points' 3x3 blocks and gradients
        Cp = np.zeros((n_points, 3, 3))
        _sum_blocks(Cp, prob.pt, _jtwj(Jl, Jl, wt))
        bl = np.zeros((n_points, 3))
        _sum_blocks(bl, prob.pt, _jtr(Jl, wr))
        # the free poses' 6x6 blocks, gradients, and the coupling
        fo = prob.free_obs
        Jpf, wtf = Jp[fo], wt[fo]
        A = prob.pose_blocks(Jpf, wtf)
        bp = np.zeros((n_free, 6))
        _sum_blocks(bp, prob.fi, _jtr(Jpf, wr[fo]))
        Hpl = _jtwj(Jpf, Jl[fo], wtf)
        A_dense = scipy.linalg.block_diag(*A) if n_free else np.zeros((0, 0))
        B = prob.coupling(Hpl) if n_free else None
        accepted = False
        while True:
            Cinv = _sym3_inverse(Cp + lam * eye3)
            if n_free:
                # the reduced camera system: (A - B C^-1 B^T) dp = -bp + B C^-1 bl
                BC = prob.reduced(Hpl, Cinv)
                S = A_dense - (BC @ B.T if prob.dense else (BC @ B.T).toarray())
                S[np.diag_indices(6 * n_free)] += lam
                rhs = -bp.reshape(-1) + BC @ bl.reshape(-1)
                try:
                    dp = scipy.linalg.cho_solve(scipy.linalg.cho_factor(S), rhs)
                except (np.linalg.LinAlgError, ValueError):
                    dp = np.linalg.lstsq(S, rhs, rcond=None)[0]
                corr = np.asarray(B.T @ dp).reshape(n_points, 3)
            else:
                dp = np.zeros(0)
                corr = np.zeros((n_points, 3))
            dl = _apply(Cinv, -bl - corr).reshape(-1)
            R2, t2, X2 = _retract(R, t, X, dp, dl, free)
            new_error = _cost(R2, t2, X2, prob, K, huber)
            if np.isfinite(new_error) and new_error < error:
                accepted = True
                break
            lam *= LAMBDA_FACTOR
            if lam >= LAMBDA_MAX:
                break
        if not accepted:
            break
        decrease = error - new_error
        R, t, X = R2, t2, X2
        lam /= LAMBDA_FACTOR
        old, error = error, new_error
        if decrease < ABSOLUTE_TOL or decrease < min_decrease * old:
            break
    return R, t, X


def _sum_blocks(out: np.ndarray, index: np.ndarray, blocks: np.ndarray) -> None:
    """out[index[n]] += blocks[n], by bincount on the flattened blocks (np.add.at is slow)."""
    m = out.shape[0]
    size = int(np.prod(out.shape[1:]))
    flat = blocks.reshape(len(blocks), size)
    for c in range(size):
        out.reshape(m, size)[:, c] += np.bincount(index, flat[:, c], minlength=m)


def schur_ba_problem(T_cw: np.ndarray, fixed: np.ndarray, points: np.ndarray,
                     obs_kf: np.ndarray, obs_pt: np.ndarray, obs_uv: np.ndarray,
                     obs_sigma: np.ndarray, K: Tuple[float, float, float, float], huber: float,
                     iterations: int, first_pass: int = 0, min_decrease: float = 1e-3
                     ) -> Tuple[np.ndarray, np.ndarray, float, float]:
    """:func:`bundle_adjustment.local_ba_problem`'s problem and result (poses (K, 4, 4)
    world->camera, points (P, 3), initial and final error over every observation), solved
    here (see the module's text)."""
    T_cw = np.asarray(T_cw, dtype=np.float64)
    fixed = np.asarray(fixed, dtype=bool)
    X = np.asarray(points, dtype=np.float64).reshape(-1, 3).copy()
    obs_kf = np.asarray(obs_kf, dtype=np.int64)
    obs_pt = np.asarray(obs_pt, dtype=np.int64)
    obs_uv = np.asarray(obs_uv, dtype=np.float64).reshape(-1, 2)
    obs_sigma = np.asarray(obs_sigma, dtype=np.float64)
    R = np.array([nearest_rotation(T[:3, :3]) for T in T_cw]).reshape(-1, 3, 3)
    t = T_cw[:, :3, 3].copy()
    free = ~fixed
    free_index = np.full(len(T_cw), -1, dtype=np.int64)
    free_index[free] = np.arange(int(free.sum()))
    n_free = int(free.sum())

    def problem(sel):
        return _Problem(obs_kf[sel], obs_pt[sel], obs_uv[sel], obs_sigma[sel], free_index,
                        len(X), n_free)

    everything = problem(slice(None))
    e0 = _cost(R, t, X, everything, K, huber)
    if 0 < first_pass < iterations:
        R, t, X = _levenberg_marquardt(R, t, X, everything, free, K, huber, first_pass,
                                       min_decrease)
        r, _, _, _ = _residuals(R, t, X, everything, K, False)
        e2 = r[:, 0] ** 2 + r[:, 1] ** 2  # whitened: the chi2 of each observation
        z = (R[obs_kf, 2, :] * X[obs_pt]).sum(axis=1) + t[obs_kf, 2]
        keep = second_round_observations(e2, z, obs_pt, len(X))
        inliers = everything if keep.all() else problem(keep)
        R, t, X = _levenberg_marquardt(R, t, X, inliers, free, K, huber,
                                       iterations - first_pass, min_decrease)
    else:
        R, t, X = _levenberg_marquardt(R, t, X, everything, free, K, huber, iterations,
                                       min_decrease)
    e1 = _cost(R, t, X, everything, K, huber)
    poses = np.tile(np.eye(4), (len(T_cw), 1, 1))
    poses[:, :3, :3] = R
    poses[:, :3, 3] = t
    poses[fixed] = T_cw[fixed]
    return poses, X, e0, e1
