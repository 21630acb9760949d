"""A 2D pose graph and its least-squares solution (sparse Gauss-Newton on SE(2)).

An edge (a, b, z, info) says: pose b seen from pose a is z, with information ``info`` (3 x 3, over x,
y, theta of z's frame). Its error is e = [Rz^T (Ra^T (tb - ta) - tz); wrap(theta_b - theta_a -
theta_z)], the form of Grisetti et al.'s tutorial on graph-based SLAM; the solver minimizes the sum
of e^T info e, robustly (Huber) for the edges marked so, with node 0 held where it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..se2 import wrap_angle

__all__ = ["Edges", "edge_errors", "optimize", "Solution", "information_in_pose_frame"]


@dataclass(frozen=True)
class Edges:
    """E edges as arrays: ``a``, ``b`` int64 (E,) node indices, ``z`` float64 (E, 3) pose of b in a,
    ``info`` float64 (E, 3, 3), ``robust`` bool (E,) (Huber-weighted; the others count in full)."""

    a: np.ndarray
    b: np.ndarray
    z: np.ndarray
    info: np.ndarray
    robust: np.ndarray

    def __len__(self) -> int:
        return int(self.a.shape[0])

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


@dataclass(frozen=True)
class Solution:
    poses: np.ndarray  # float64 (n, 3)
    iterations: int
    chi2: np.ndarray  # per edge, e^T info e at the solution (E,)
    cost_start: float  # sum of the (robust) costs before and after
    cost_end: float


def _costs(chi2: np.ndarray, robust: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
    """Huber: each edge's cost and its weight (1 inside delta^2, delta / sqrt(chi2) beyond), robust edges only."""
    w = np.ones_like(chi2)
    cost = chi2.copy()
    big = robust & (chi2 > delta * delta)
    r = np.sqrt(chi2[big])
    w[big] = delta / r
    cost[big] = 2.0 * delta * r - delta * delta
    return cost, w


def optimize(poses: np.ndarray, edges: Edges, iterations: int = 20, huber: float = 3.0,
             tolerance: float = 1e-6) -> Solution:
    """Minimize the edges' summed (robust) squared errors over the poses, node 0 fixed. ``poses`` float64
    (n, 3) is the start (not changed); ``huber``: the robust edges' kernel width (in units of chi)."""
    x = np.array(poses, dtype=np.float64)
    n = x.shape[0]
    e, ja, jb = edge_errors(x, edges)
    chi2 = np.einsum("ei,eij,ej->e", e, edges.info, e)
    cost, w = _costs(chi2, edges.robust, huber)
    start = float(cost.sum())
    it = 0
    if len(edges) == 0 or n < 2:
        return Solution(x, 0, chi2, start, start)
    idx = np.hstack((3 * edges.a[:, None] + np.arange(3), 3 * edges.b[:, None] + np.arange(3)))  # (E, 6)
    blocks = ((slice(0, 3), slice(0, 3)), (slice(0, 3), slice(3, 6)), (slice(3, 6), slice(0, 3)),
              (slice(3, 6), slice(3, 6)))  # H's 3 x 3 blocks of each edge: (a, a), (a, b), (b, a), (b, b)
    rows = np.concatenate([np.repeat(idx[:, i, None], 3, axis=2).ravel() for i, _ in blocks])
    cols = np.concatenate([np.repeat(idx[:, None, j], 3, axis=1).ravel() for _, j in blocks])
    for it in range(1, iterations + 1):
        jac = np.concatenate((ja, jb), axis=2)  # (E, 3, 6): the error's Jacobian over both poses
        om = edges.info * w[:, None, None]
        h = np.einsum("eki,ekl,elj->eij", jac, om, jac)
        g = np.zeros(3 * n)
        grad = np.einsum("eki,ekl,el->ei", jac, om, e)
        np.add.at(g, idx[:, :3].ravel(), grad[:, :3].ravel())
        np.add.at(g, idx[:, 3:].ravel(), grad[:, 3:].ravel())
        hm = sp.coo_matrix((np.concatenate([h[:, i, j].ravel() for i, j in blocks]), (rows, cols)),
                           shape=(3 * n, 3 * n)).tocsr()
        hm = hm + sp.diags(np.r_[np.full(3, 1e12), np.full(3 * n - 3, 1e-9)])  # node 0 held; no singular H
        dx = spla.spsolve(hm.tocsc(), -g)
        x += dx.reshape(n, 3)
        x[:, 2] = wrap_angle(x[:, 2])
        e, ja, jb = edge_errors(x, edges)
        chi2 = np.einsum("ei,eij,ej->e", e, edges.info, e)
        cost, w = _costs(chi2, edges.robust, huber)
        if np.abs(dx).max() < tolerance:
            break
    return Solution(x, it, chi2, start, float(cost.sum()))
