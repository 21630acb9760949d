"""A 2D pose graph and its least-squares solution (sparse Gauss-Newton on SE(2)).

An edge (a, b, z, info) says: pose b seen from pose a is z, with information ``info`` (3 x 3, over x,
y, theta of z's frame). Its error is e = [Rz^T (Ra^T (tb - ta) - tz); wrap(theta_b - theta_a -
theta_z)], the form of Grisetti et al.'s tutorial on graph-based SLAM; the solver minimizes the sum
of e^T info e with node 0 held where it is.

Edges marked ``robust`` (loop closures) may be wrong. They are weighed by graduated non-convexity with
a truncated-least-squares cost (Yang et al., "Graduated non-convexity for robust spatial perception",
2020): the first solution weighs every edge in full; then, step by step, an edge whose chi-square is
above ``robust_chi2`` loses its weight, the cut growing sharper at each step until each robust edge
counts fully or not at all. It starts convex, so it needs no good first guess (a loop the odometry
missed by metres still closes), and it ends with the largest set of loops the other edges agree with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..kernels.posegraph import normal_equations
from ..se2 import wrap_angle

__all__ = ["Edges", "edge_errors", "optimize", "Solution", "information_in_pose_frame"]

GNC_STEP = 1.4  # growth of the truncation's sharpness per graduation step (Yang et al.'s value)


@dataclass(frozen=True)
class Edges:
    """E edges as arrays: ``a``, ``b`` int64 (E,) node indices, ``z`` float64 (E, 3) pose of b in a,
    ``info`` float64 (E, 3, 3), ``robust`` bool (E,) (edges that may be outliers, see the module
    docstring; the others always count in full)."""

    a: np.ndarray
    b: np.ndarray
    z: np.ndarray
    info: np.ndarray
    robust: np.ndarray

    def __len__(self) -> int:
        return int(self.a.shape[0])

    @staticmethod
    def empty() -> "Edges":
        return Edges(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)),
                     np.zeros(0, bool))

    @staticmethod
    def concat(parts: list["Edges"]) -> "Edges":
        parts = [p for p in parts if len(p)] or [Edges.empty()]
        return Edges(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("a", "b", "z", "info", "robust")))

    def subset(self, keep: np.ndarray) -> "Edges":
        return Edges(self.a[keep], self.b[keep], self.z[keep], self.info[keep], self.robust[keep])


def _rot_t(theta: np.ndarray) -> np.ndarray:
    """R(theta)^T for each angle: (E, 2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack((np.stack((c, s), -1), np.stack((-s, c), -1)), -2)


def information_in_pose_frame(info: np.ndarray, theta: float) -> np.ndarray:
    """An information (3 x 3) over a pose's world-frame perturbation (x, y, theta), as a scan matcher's
    J^T J is, expressed over the error of an edge that ends at that pose (its x, y in the pose's own
    frame, heading ``theta``): T^T info T with T = diag(R(theta), 1). Headings other than 0 rotate the
    directions a match holds: along a corridor in world y, the weak direction is the pose's own x."""
    c, s = np.cos(theta), np.sin(theta)
    t = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return t.T @ np.asarray(info, dtype=np.float64) @ t


def edge_errors(poses: np.ndarray, edges: Edges) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each edge's error e (E, 3) and its Jacobians with respect to pose a and pose b (E, 3, 3)."""
    pa, pb = poses[edges.a], poses[edges.b]
    rz_t = _rot_t(edges.z[:, 2])
    ra_t = _rot_t(pa[:, 2])
    d = pb[:, :2] - pa[:, :2]
    local = np.einsum("eij,ej->ei", ra_t, d)
    e = np.empty((len(edges), 3))
    e[:, :2] = np.einsum("eij,ej->ei", rz_t, local - edges.z[:, :2])
    e[:, 2] = wrap_angle(pb[:, 2] - pa[:, 2] - edges.z[:, 2])
    c, s = np.cos(pa[:, 2]), np.sin(pa[:, 2])
    d_ra_t = np.einsum("eij,ej->ei", np.stack((np.stack((-s, c), -1), np.stack((-c, -s), -1)), -2), d)
    rr = np.einsum("eij,ejk->eik", rz_t, ra_t)
    ja = np.zeros((len(edges), 3, 3))
    jb = np.zeros((len(edges), 3, 3))
    ja[:, :2, :2] = -rr
    ja[:, :2, 2] = np.einsum("eij,ej->ei", rz_t, d_ra_t)
    ja[:, 2, 2] = -1.0
    jb[:, :2, :2] = rr
    jb[:, 2, 2] = 1.0
    return e, ja, jb


def _chi2(poses: np.ndarray, edges: Edges) -> np.ndarray:
    e, _, _ = edge_errors(poses, edges)
    return np.einsum("ei,eij,ej->e", e, edges.info, e)


@dataclass(frozen=True)
class Solution:
    poses: np.ndarray  # float64 (n, 3)
    iterations: int  # Gauss-Newton steps, over all graduation steps
    chi2: np.ndarray  # per edge, e^T info e at the solution (E,)
    weight: np.ndarray  # per edge, its weight at the solution: 1, or for robust edges 0..1 (E,)
    cost_start: float  # summed weighted chi-square before and after
    cost_end: float

    @property
    def inliers(self) -> np.ndarray:
        """The robust edges the solution kept (weight above one half), bool (E,); False elsewhere."""
        return self.weight > 0.5


def _tls_weights(chi2: np.ndarray, mu: float, bound: float) -> np.ndarray:
    """Graduated truncated least squares: 1 well inside the bound, 0 well outside, a ramp between whose
    width shrinks as ``mu`` grows."""
    lo = bound * mu / (mu + 1.0)
    hi = bound * (mu + 1.0) / mu
    with np.errstate(over="ignore", divide="ignore"):  # chi2 near 0: the ramp is not used there
        ramp = np.sqrt(bound * mu * (mu + 1.0) / chi2) - mu
    return np.clip(np.where(chi2 <= lo, 1.0, np.where(chi2 >= hi, 0.0, ramp)), 0.0, 1.0)


class _Normal:
    """The sparse normal equations of a fixed set of edges, their structure and its ordering found once."""

    # the normal matrix is symmetric positive definite: LU without pivoting, in symmetric mode, is its
    # Cholesky factorization in effect
    LU_OPTIONS = {"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}

    def __init__(self, n: int, edges: Edges):
        self.n = n
        self.edges = edges
        idx = np.hstack((3 * edges.a[:, None] + np.arange(3), 3 * edges.b[:, None] + np.arange(3)))  # (E, 6)
        rows = np.repeat(idx[:, :, None], 6, axis=2).ravel()
        cols = np.repeat(idx[:, None, :], 6, axis=1).ravel()
        # node 0 held where it is; a tiny diagonal keeps a node no edge reaches solvable
        self.diag = np.r_[np.full(3, 1e12), np.full(3 * n - 3, 1e-9)]
        self.rows = np.r_[rows, np.arange(3 * n)]
        self.cols = np.r_[cols, np.arange(3 * n)]
        self._structure()
        self.perm: np.ndarray | None = None  # the fill-reducing ordering: unknown i goes to place perm[i]
        self.order: np.ndarray | None = None

    def _structure(self) -> None:
        """The compressed-column structure of the entries (rows, cols): each entry's place among the
        matrix's nonzeros (duplicates summed into one), found once for all steps."""
        size = 3 * self.n
        keys, self.slot = np.unique(self.cols * size + self.rows, return_inverse=True)  # column-major order
        self.indices = (keys % size).astype(np.int32)
        self.indptr = np.searchsorted(keys // size, np.arange(size + 1)).astype(np.int32)
        k = 36 * len(self.edges)
        self.edge_slot = self.slot[:k]  # the edges' 6 x 6 blocks, edge by edge; the diagonal's after
        self.diag_data = np.bincount(self.slot[k:], weights=self.diag, minlength=len(self.indices))

    def step(self, x: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """One Gauss-Newton step from ``x`` with each edge's information times ``weight``."""
        ed = self.edges
        data, g = normal_equations(x, ed.a, ed.b, ed.z, ed.info, weight, self.edge_slot, len(self.indices))
        data += self.diag_data
        size = 3 * self.n
        matrix = sp.csc_matrix((data, self.indices, self.indptr), shape=(size, size))
        if self.perm is None:
            # a minimum-degree ordering of A^T + A keeps the factor sparse; the structure does not change
            # between steps, so it is found once and the matrix then built in that order
            lu = spla.splu(matrix, permc_spec="MMD_AT_PLUS_A", **self.LU_OPTIONS)
            self.perm = lu.perm_c
            self.order = np.argsort(self.perm)  # the unknown at each place
            self.rows, self.cols = self.perm[self.rows], self.perm[self.cols]
            self._structure()
            return lu.solve(-g).reshape(self.n, 3)
        lu = spla.splu(matrix, permc_spec="NATURAL", **self.LU_OPTIONS)
        return lu.solve(-g[self.order])[self.perm].reshape(self.n, 3)


def optimize(poses: np.ndarray, edges: Edges, iterations: int = 20, robust_chi2: float = 9.0,
             graduation_steps: int = 30, graduation: float = GNC_STEP, tolerance: float = 1e-6) -> Solution:
    """Minimize the edges' summed squared errors over the poses, node 0 fixed, robust edges by graduated
    non-convexity (module docstring). ``poses`` float64 (n, 3) is the start (not changed);
    ``iterations``: Gauss-Newton steps at most per graduation step; ``robust_chi2``: the chi-square above
    which a robust edge is an outlier; ``graduation_steps``: at most this many, each sharpening the cut
    by ``graduation`` (coarser steps: a quicker, rougher solution)."""
    x = np.array(poses, dtype=np.float64)
    n = x.shape[0]
    weight = np.ones(len(edges))
    chi2 = _chi2(x, edges) if len(edges) else np.zeros(0)
    start = float(chi2.sum())
    if len(edges) == 0 or n < 2:
        return Solution(x, 0, chi2, weight, start, start)
    normal = _Normal(n, edges)
    robust = edges.robust
    steps = 0
    mu = None
    for _ in range(graduation_steps if robust.any() else 1):
        for _ in range(iterations):
            dx = normal.step(x, weight)
            x += dx
            x[:, 2] = wrap_angle(x[:, 2])
            steps += 1
            if np.abs(dx).max() < tolerance:
                break
        if not robust.any():
            break
        chi2 = _chi2(x, edges)
        if mu is None:  # the first, convex, solution sets where the graduation starts
            worst = float(chi2[robust].max())
            mu = robust_chi2 / max(2.0 * worst - robust_chi2, 1e-12)
        else:
            mu *= graduation
        new = np.where(robust, _tls_weights(chi2, mu, robust_chi2), 1.0)
        settled = np.all((new[robust] == 0.0) | (new[robust] == 1.0)) and np.array_equal(new, weight)
        weight = new
        if settled:
            break
    # the last weights' solution
    for _ in range(iterations):
        dx = normal.step(x, weight)
        x += dx
        x[:, 2] = wrap_angle(x[:, 2])
        steps += 1
        if np.abs(dx).max() < tolerance:
            break
    chi2 = _chi2(x, edges)
    return Solution(x, steps, chi2, weight, start, float((weight * chi2).sum()))
