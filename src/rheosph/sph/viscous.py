"""Viscous operators beyond the pair Laplacian itself (``sph.laplacian_viscous_accel``): the
shear rate that feeds mu(gamma_dot), renormalised so that it is exact for linear fields at
walls and free surfaces; the Laplacian's per-particle normalisation on the present
arrangement; the exact Jacobi diagonal of the implicit matrix (issue 13; docs/method.md).
"""

import math

import numpy as np
from numba import njit, prange

from .._numba import DEVICE, PARALLEL
from .operators import MORRIS_EPS, morris_pair_weight, morris_wall_weight, pair_offset, wall_normal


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
                         period, correct, out, grad):
    """Shear rate gamma_dot = sqrt(gamma : gamma), gamma = grad v + grad v^T [1/s], into ``out``
    (N,), from a velocity gradient that is exact for linear fields at walls and free surfaces:

        G_i = sum_j V_j (v_j - v_i) (x) gradW_ij,   M_i = sum_j V_j (x_j - x_i) (x) gradW_ij,
        grad v_i = G_i M_i^-1   (``correct``; kernel-gradient renormalisation, Bonet & Lok 1999),

    the sums running over the fluid neighbours and the wall particles. A wall particle
    carries the velocity that puts the no-slip point on the wall face: the wall's velocity
    ``vb`` minus the tangential part of v_i - vb (mirrored), scaled by ``wall``. Where M_i is
    near-singular (fewer than a plane of neighbours) the uncorrected G_i is used.
    ``grad`` (N, 9) receives grad v row by row (grad[i, 3 c + d] = d v_c / d x_d) unless it
    has no rows.
    """
    tensor = grad.shape[0] > 0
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
        if tensor:
            for c in range(3):
                for e in range(3):
                    grad[i, 3 * c + e] = g[c, e]
        e00 = 2.0 * g[0, 0]
        e11 = 2.0 * g[1, 1]
        e22 = 2.0 * g[2, 2]
        e01 = g[0, 1] + g[1, 0]
        e02 = g[0, 2] + g[2, 0]
        e12 = g[1, 2] + g[2, 1]
        out[i] = math.sqrt(e00 * e00 + e11 * e11 + e22 * e22 + 2.0 * (e01 * e01 + e02 * e02 + e12 * e12))


#: a particle whose summation density is below this fraction of rho0 has an incomplete
#: neighbourhood (free surface): it keeps the lattice normalisation
LOCAL_SCALE_MIN_DENSITY = 0.97


@njit(**PARALLEL)
def laplacian_local_scale(x, rho, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, vol_b, h, period, rho0,
                          fallback, out):
    """Per-particle normalisation [1] of the Morris pair Laplacian on the particles' present
    arrangement: s_i = 1 / L_i(|x - x_i|^2 / 6) (the field whose Laplacian is 1), that is

        s_i = 3 / sum_j V_j (-dW/r) r^4 / (r^2 + eps h^2)

    over fluid and wall neighbours (walls continue the field, as in the operator's mirror).
    On a cubic lattice's interior it equals ``morris_lattice_scale``; on sheared or disordered
    arrangements it differs by up to about 1 % (measured: 0.9874-0.998 in a sliding channel),
    which the lattice value left as a bias that did not shrink with the spacing. A particle
    with rho_i < LOCAL_SCALE_MIN_DENSITY rho0 (free surface) takes ``fallback``."""
    per = (period[0], period[1], period[2])
    eps2 = MORRIS_EPS * h * h
    for i in prange(x.shape[0]):
        if rho[i] < LOCAL_SCALE_MIN_DENSITY * rho0:
            out[i] = fallback
            continue
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        acc = 0.0
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, np.uint64(ff_idx[s]), per)
            r2 = dx * dx + dy * dy + dz * dz
            acc -= m / rho[np.uint64(ff_idx[s])] * ff_f[s] * r2 * r2 / (r2 + eps2)
        for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
            dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, np.uint64(fb_idx[s]), per)
            r2 = dx * dx + dy * dy + dz * dz
            acc -= vol_b[np.uint64(fb_idx[s])] * fb_f[s] * r2 * r2 / (r2 + eps2)
        out[i] = 3.0 / acc if acc > 0.0 else fallback


@njit(**PARALLEL)
def laplacian_jacobi_diagonal(x, rho, mu, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, psi_b, wall, h,
                              period, dt, scale, out):
    """Diagonal of A = I - dt L_mu for ``sph.laplacian_viscous_accel`` with the same weights
    (per component, into ``out`` (N, 3)): 1 - dt [sum_j w_ij + sum_b w_ib (2 - n_c^2)], the
    wall term from the mirrored tangential velocity 2 v_i - (v_i . n) n."""
    per = (period[0], period[1], period[2])
    eps2 = MORRIS_EPS * h * h
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        mu_i = mu[i]
        rho_i = rho[i]
        s_i = scale[i]
        acc = 0.0
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
            r2 = dx * dx + dy * dy + dz * dz
            acc += morris_pair_weight(s_i, scale[j], m, mu_i, mu[j], rho_i, rho[j], ff_f[s], r2, eps2)
        wb = 0.0
        nx = 0.0
        ny = 0.0
        nz = 0.0
        if wall != 0.0 and fb_start[i + 1] > fb_start[i]:
            nx, ny, nz = wall_normal(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per)
            for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
                b = np.uint64(fb_idx[s])
                dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
                r2 = dx * dx + dy * dy + dz * dz
                wb += morris_wall_weight(s_i, wall, psi_b[b], mu_i, rho_i, fb_f[s], r2, eps2)
        out[i, 0] = 1.0 - dt * (acc + wb * (2.0 - nx * nx))
        out[i, 1] = 1.0 - dt * (acc + wb * (2.0 - ny * ny))
        out[i, 2] = 1.0 - dt * (acc + wb * (2.0 - nz * nz))


@njit(**PARALLEL)
def transpose_stress_accel(x, rho, mu, grad, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, vol_b, wall,
                           period, out):
    """The part of the generalized-Newtonian stress divergence that the pair Laplacian leaves out,
    a_i = (1/rho_i) div(mu (grad v)^T)_i [m/s^2], for T_al = mu d v_a / d x_l:

        a_i,l = (1/rho_i) sum_j V_j (T_j - T_i)_al gradW_ij,a

    over the fluid neighbours (the difference form: a wall particle, T_b = T_i, adds nothing).
    The symmetric form sum_j V_j (T_i + T_j) gradW_ij conserves momentum pairwise but adds
    T_i sum V gradW wherever the neighbourhood's kernel-gradient sum is not zero: at walls
    sampled off the lattice that was an O(T / h) force (the circular Couette flow of
    docs/method.md slipped 18 % at its rotating wall with it, 11.6 % with this form). ``grad``
    (N, 9): grad[i, 3 a + l] = d v_a / d x_l (``corrected_shear_rate``). For incompressible
    flow div(mu grad v^T) = grad mu . grad v^T: zero for a uniform mu, not zero wherever mu
    varies across a curved flow. ``xb``, the wall lists, ``vol_b`` and ``wall`` are accepted for
    the common signature and not used."""
    per = (period[0], period[1], period[2])
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        mu_i = mu[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
            f = m / rho[j] * ff_f[s]
            mu_j = mu[j]
            # (T_i + T_j)_al gradW_a, gradW = f (dx, dy, dz); T_al = mu grad[3 a + l]
            for l in range(3):
                t0 = mu_j * grad[j, l] - mu_i * grad[i, l]
                t1 = mu_j * grad[j, 3 + l] - mu_i * grad[i, 3 + l]
                t2 = mu_j * grad[j, 6 + l] - mu_i * grad[i, 6 + l]
                c = f * (t0 * dx + t1 * dy + t2 * dz)
                if l == 0:
                    ax += c
                elif l == 1:
                    ay += c
                else:
                    az += c
        inv = 1.0 / rho[i]
        out[i, 0] = ax * inv
        out[i, 1] = ay * inv
        out[i, 2] = az * inv
