"""The shear rate that feeds mu(gamma_dot): a velocity gradient renormalised so that it is
exact for linear fields at walls and free surfaces (issue 13; docs/method.md, "The shear
rate that feeds mu").
"""

import math

import numpy as np
from numba import njit, prange

from .._numba import DEVICE, PARALLEL
from .operators import pair_offset, wall_normal


@njit(**DEVICE)
def _accumulate(g, mm, u0, u1, u2, f, dx, dy, dz):
    """g += u (x) (f x_ij) and the upper triangle of mm += (x_j - x_i) (x) (f x_ij), f = V dW/r."""
    gw0 = f * dx
    gw1 = f * dy
    gw2 = f * dz
    g[0, 0] += u0 * gw0
    g[0, 1] += u0 * gw1
    g[0, 2] += u0 * gw2
    g[1, 0] += u1 * gw0
    g[1, 1] += u1 * gw1
    g[1, 2] += u1 * gw2
    g[2, 0] += u2 * gw0
    g[2, 1] += u2 * gw1
    g[2, 2] += u2 * gw2
    mm[0, 0] -= dx * gw0
    mm[0, 1] -= dx * gw1
    mm[0, 2] -= dx * gw2
    mm[1, 1] -= dy * gw1
    mm[1, 2] -= dy * gw2
    mm[2, 2] -= dz * gw2


@njit(**PARALLEL)
def corrected_shear_rate(x, v, rho, xb, vb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, psi_b, vol_b, wall,
                         period, correct, out):
    """Shear rate gamma_dot = sqrt(gamma : gamma), gamma = grad v + grad v^T [1/s], into ``out``
    (N,), from a velocity gradient that is exact for linear fields at walls and free surfaces:

        G_i = sum_j V_j (v_j - v_i) (x) gradW_ij,   M_i = sum_j V_j (x_j - x_i) (x) gradW_ij,
        grad v_i = G_i M_i^-1   (``correct``; kernel-gradient renormalisation, Bonet & Lok 1999),

    the sums running over the fluid neighbours and the wall particles. A wall particle
    carries the velocity that puts the no-slip point on the wall face: the wall's velocity
    ``vb`` minus the tangential part of v_i - vb (mirrored), scaled by ``wall``. Where M_i is
    near-singular (fewer than a plane of neighbours) the uncorrected G_i is used.
    """
    per = (period[0], period[1], period[2])
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        g = np.zeros((3, 3))
        mm = np.zeros((3, 3))
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
            f = m / rho[j] * ff_f[s]
            u0 = v[j, 0] - vi0
            u1 = v[j, 1] - vi1
            u2 = v[j, 2] - vi2
            _accumulate(g, mm, u0, u1, u2, f, dx, dy, dz)
        if wall != 0.0 and fb_start[i + 1] > fb_start[i]:
            nx, ny, nz = wall_normal(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per)
            for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
                b = np.uint64(fb_idx[s])
                dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
                f = wall * vol_b[b] * fb_f[s]
                # v_b - v_i = -(2 (v_i - vb)_t + (v_i - vb)_n n)
                r0 = vi0 - vb[b, 0]
                r1 = vi1 - vb[b, 1]
                r2 = vi2 - vb[b, 2]
                rn = r0 * nx + r1 * ny + r2 * nz
                u0 = -(2.0 * r0 - rn * nx)
                u1 = -(2.0 * r1 - rn * ny)
                u2 = -(2.0 * r2 - rn * nz)
                _accumulate(g, mm, u0, u1, u2, f, dx, dy, dz)
        if correct:
            # symmetric M: its inverse by cofactors
            m00, m01, m02 = mm[0, 0], mm[0, 1], mm[0, 2]
            m11, m12, m22 = mm[1, 1], mm[1, 2], mm[2, 2]
            c00 = m11 * m22 - m12 * m12
            c01 = m02 * m12 - m01 * m22
            c02 = m01 * m12 - m02 * m11
            det = m00 * c00 + m01 * c01 + m02 * c02
            if det > 0.05:  # a full neighbourhood has det 1; a lone particle near 0
                inv = 1.0 / det
                mi = np.empty((3, 3))
                mi[0, 0] = c00 * inv
                mi[0, 1] = mi[1, 0] = c01 * inv
                mi[0, 2] = mi[2, 0] = c02 * inv
                mi[1, 1] = (m00 * m22 - m02 * m02) * inv
                mi[1, 2] = mi[2, 1] = (m01 * m02 - m00 * m12) * inv
                mi[2, 2] = (m00 * m11 - m01 * m01) * inv
                g = g @ mi
        # g[c, d] ~ d v_c / d x_d
        e00 = 2.0 * g[0, 0]
        e11 = 2.0 * g[1, 1]
        e22 = 2.0 * g[2, 2]
        e01 = g[0, 1] + g[1, 0]
        e02 = g[0, 2] + g[2, 0]
        e12 = g[1, 2] + g[2, 1]
        out[i] = math.sqrt(e00 * e00 + e11 * e11 + e22 * e22 + 2.0 * (e01 * e01 + e02 * e02 + e12 * e12))
