"""The pose graph's normal equations, summed edge by edge (the Gauss-Newton step of
:mod:`coopslam.posegraph.graph`).

An edge (a, b, z, info) has the error e = [Rz^T (Ra^T (tb - ta) - tz); wrap(theta_b - theta_a - theta_z)]
and the Jacobian J = [Ja | Jb] (3 x 6) over the two poses; its share of the normal equations is
J^T W J and J^T W e with W = weight * info. Plain-NumPy twin: :func:`coopslam.kernels.reference.normal_equations_dense`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .se2 import wrap_angle

__all__ = ["normal_equations"]


@njit(cache=True, nogil=True)
def normal_equations(poses, a, b, z, info, weight, slot, n_slots):
    """The normal matrix's nonzeros and the gradient at ``poses`` float64 (n, 3).

    a, b: int64 (E,) the edges' nodes; z: float64 (E, 3); info: float64 (E, 3, 3); weight: float64 (E,);
    slot: int64 (36 E,): where entry (i, j) of edge e's 6 x 6 block (unknowns 3a..3a+2, 3b..3b+2, in
    that order) goes among the ``n_slots`` nonzeros, entries of one place summed in edge order.
    Returns (data float64 (n_slots,), g float64 (3 n,))."""
    data = np.zeros(n_slots)
    g = np.zeros(3 * poses.shape[0])
    jac = np.zeros((3, 6))
    jtw = np.empty((6, 3))
    err = np.empty(3)
    for k in range(a.shape[0]):
        pa = poses[a[k]]
        pb = poses[b[k]]
        ca, sa = np.cos(pa[2]), np.sin(pa[2])
        cz, sz = np.cos(z[k, 2]), np.sin(z[k, 2])
        dx = pb[0] - pa[0]
        dy = pb[1] - pa[1]
        lx = ca * dx + sa * dy - z[k, 0]  # Ra^T (tb - ta) - tz
        ly = -sa * dx + ca * dy - z[k, 1]
        err[0] = cz * lx + sz * ly
        err[1] = -sz * lx + cz * ly
        err[2] = wrap_angle(pb[2] - pa[2] - z[k, 2])
        # Rz^T Ra^T, and Rz^T d(Ra^T)/d(theta_a) (tb - ta)
        r00 = cz * ca - sz * sa
        r01 = cz * sa + sz * ca
        r10 = -sz * ca - cz * sa
        r11 = -sz * sa + cz * ca
        tx = -sa * dx + ca * dy
        ty = -ca * dx - sa * dy
        jac[0, 0], jac[0, 1], jac[0, 2] = -r00, -r01, cz * tx + sz * ty
        jac[1, 0], jac[1, 1], jac[1, 2] = -r10, -r11, -sz * tx + cz * ty
        jac[2, 2] = -1.0
        jac[0, 3], jac[0, 4] = r00, r01
        jac[1, 3], jac[1, 4] = r10, r11
        jac[2, 5] = 1.0
        w = weight[k]
        for i in range(6):
            for j in range(3):
                acc = 0.0
                for q in range(3):
                    acc += jac[q, i] * info[k, q, j]
                jtw[i, j] = acc * w
        base = 36 * k
        for i in range(6):
            gi = 0.0
            for q in range(3):
                gi += jtw[i, q] * err[q]
            g[3 * (a[k] if i < 3 else b[k]) + i % 3] += gi
            for j in range(6):
                acc = 0.0
                for q in range(3):
                    acc += jtw[i, q] * jac[q, j]
                data[slot[base + 6 * i + j]] += acc
    return data, g
