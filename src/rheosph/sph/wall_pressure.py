"""Pressure operators with pressure unknowns on the wall particles too.

The discrete divergence D maps fluid velocities to the rate of change of the density of
every particle, fluid and wall (walls are static):

.. math::

    (D v)_a = \\sum_j m_j (v_a - v_j) \\cdot \\nabla W_{aj}, \\qquad v_b = 0,

with m_j = m for fluid and psi_b for wall neighbours. Its transpose is the pressure
acceleration, with pi = p / rho^2 [m^5 / (kg s^2)] on every particle:

.. math::

    a_k = -(D^T \\pi)_k = -\\sum_{j \\in F} m (\\pi_k + \\pi_j) \\nabla W_{kj}
          - \\sum_{b \\in B} (\\psi_b \\pi_k + m \\pi_b) \\nabla W_{kb}.

So the pressure system dt^2 D D^T pi = rho* - rho0 is symmetric positive (semi)definite
and conjugate gradients apply. The wall particles carry their own pressure, so a
fluid particle whose neighbourhood the wall completes is pushed off the wall by the
wall's pressure (with pi only on the fluid, such a particle is never supported). For
lattice walls (psi_b = m) the wall term is the usual symmetric pair term.
"""

import numpy as np
from numba import njit, prange

from .._numba import DEVICE, PARALLEL
from ..kernels import kernel_coefficients, kernel_pair
from .operators import _grad_factor, pair_offset, pair_vector, periodic_lengths


@njit(**PARALLEL)
def divergence_all(x, v, xb, ff_start, ff_idx, ff_f, ff_g, fb_start, fb_idx, fb_f, bf_start, bf_idx, bf_f, m,
                   psi_b, period, out_f, out_b):
    """(D v) for fluid rows (``out_f``, (N,)) and wall rows (``out_b``, (Nb,)) [kg/(m^3 s)].

    ``ff_f``, ``fb_f``, ``bf_f`` are the step's kernel-gradient factors dW(r)/r of each pair
    (``grad_factors``), so the iteration evaluates no kernel. ``ff_g`` (3, pairs): the fluid
    pairs' gradients themselves (``within_support``), read instead of the factor and the
    neighbour's position; with no columns the factors are used."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    n = x.shape[0]
    stored = ff_g.shape[1] != 0
    for i in prange(n):
        acc = 0.0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        if stored:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                acc += (vi0 - v[j, 0]) * ff_g[0, s] + (vi1 - v[j, 1]) * ff_g[1, s] + (vi2 - v[j, 2]) * ff_g[2, s]
        else:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
                acc += ff_f[s] * ((vi0 - v[j, 0]) * dx + (vi1 - v[j, 1]) * dy + (vi2 - v[j, 2]) * dz)
        out_f[i] = divergence_wall_pairs(m * acc, xi0, xi1, xi2, vi0, vi1, vi2, xb, fb_start, fb_idx, fb_f, psi_b,
                                         i, per)
    for b in prange(xb.shape[0]):
        out_b[b] = divergence_wall_row(x, v, xb, bf_start, bf_idx, bf_f, m, b, per)


@njit(**DEVICE)
def divergence_wall_pairs(acc, xi0, xi1, xi2, vi0, vi1, vi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per):
    """``acc`` (fluid row i of D v over its fluid pairs) plus its wall pairs, sum_b psi_b
    (v_i . gradW_ib) (static walls), added one by one."""
    for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
        b = np.uint64(fb_idx[s])
        dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
        acc += psi_b[b] * fb_f[s] * (vi0 * dx + vi1 * dy + vi2 * dz)
    return acc


@njit(**DEVICE)
def divergence_wall_row(x, v, xb, bf_start, bf_idx, bf_f, m, b, per):
    """Wall row b of D v: -m sum_j v_j . gradW_bj over its fluid neighbours (static walls)."""
    acc = 0.0
    xb0 = xb[b, 0]
    xb1 = xb[b, 1]
    xb2 = xb[b, 2]
    for s in range(np.uint64(bf_start[b]), np.uint64(bf_start[b + 1])):
        j = np.uint64(bf_idx[s])
        dx, dy, dz = pair_offset(xb0, xb1, xb2, x, j, per)
        acc -= bf_f[s] * (v[j, 0] * dx + v[j, 1] * dy + v[j, 2] * dz)
    return m * acc


@njit(**PARALLEL)
def add_divergence_of_uniform(x, xb, fb_start, fb_idx, fb_f, bf_start, bf_idx, bf_f, m, psi_b, period, u, out_f,
                              out_b):
    """Add D applied to the uniform velocity ``u`` (3,) [m/s] to ``out_f``, ``out_b``.

    The fluid-fluid terms vanish ((u - u) . gradW = 0), so only the fluid-wall pairs count:
    D(v + u) = D v + D u costs O(wall pairs) when D v is known (a uniform acceleration
    between two solves, such as gravity)."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    u0 = u[0]
    u1 = u[1]
    u2 = u[2]
    for i in prange(x.shape[0]):
        # a fluid row's wall pairs as D v has them, with v_i = u (its fluid pairs give 0)
        out_f[i] += divergence_wall_pairs(0.0, x[i, 0], x[i, 1], x[i, 2], u0, u1, u2, xb, fb_start, fb_idx, fb_f,
                                          psi_b, i, per)
    for b in prange(xb.shape[0]):
        acc = 0.0
        for s in range(np.uint64(bf_start[b]), np.uint64(bf_start[b + 1])):
            j = np.uint64(bf_idx[s])
            dx, dy, dz = pair_offset(xb[b, 0], xb[b, 1], xb[b, 2], x, j, per)
            acc -= bf_f[s] * (u0 * dx + u1 * dy + u2 * dz)
        out_b[b] += m * acc


@njit(**PARALLEL)
def pressure_accel_walls(x, pi_f, pi_b, xb, ff_start, ff_idx, ff_f, ff_g, fb_start, fb_idx, fb_f, m, psi_b,
                         period, out, scale=1.0, accumulate=False):
    """a = -D^T pi [m/s^2] (see the module docstring), with the pair factors (and, where
    stored, the fluid pairs' gradients ``ff_g``) of ``divergence_all``.

    Writes ``out = scale * a``, or adds it (``accumulate``): v += dt a in the same pass."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    n = x.shape[0]
    stored = ff_g.shape[1] != 0
    for k in prange(n):
        pk = pi_f[k]
        xk0 = x[k, 0]
        xk1 = x[k, 1]
        xk2 = x[k, 2]
        ax = 0.0
        ay = 0.0
        az = 0.0
        if stored:
            for s in range(np.uint64(ff_start[k]), np.uint64(ff_start[k + 1])):
                f = -m * (pk + pi_f[np.uint64(ff_idx[s])])
                ax += f * ff_g[0, s]
                ay += f * ff_g[1, s]
                az += f * ff_g[2, s]
        else:
            for s in range(np.uint64(ff_start[k]), np.uint64(ff_start[k + 1])):
                j = np.uint64(ff_idx[s])
                dx, dy, dz = pair_offset(xk0, xk1, xk2, x, j, per)
                f = -m * (pk + pi_f[j]) * ff_f[s]
                ax += f * dx
                ay += f * dy
                az += f * dz
        for s in range(np.uint64(fb_start[k]), np.uint64(fb_start[k + 1])):
            b = np.uint64(fb_idx[s])
            dx, dy, dz = pair_offset(xk0, xk1, xk2, xb, b, per)
            f = -(psi_b[b] * pk + m * pi_b[b]) * fb_f[s]
            ax += f * dx
            ay += f * dy
            az += f * dz
        if accumulate:
            out[k, 0] += scale * ax
            out[k, 1] += scale * ay
            out[k, 2] += scale * az
        else:
            out[k, 0] = scale * ax
            out[k, 1] = scale * ay
            out[k, 2] = scale * az


@njit(**PARALLEL)
def wall_diagonal(x, xb, bf_start, bf_idx, m, h, dW, period, out):
    """Diagonal of D D^T for the wall rows: sum_j m^2 |gradW_bj|^2 over fluid neighbours j.
    (For a fluid row it is rho_i / alpha_i, see ``density_alpha``.)"""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    c = kernel_coefficients(dW, dW, h)
    for b in prange(xb.shape[0]):
        sq = 0.0
        for s in range(np.uint64(bf_start[b]), np.uint64(bf_start[b + 1])):
            j = np.uint64(bf_idx[s])
            dx, dy, dz, r = pair_vector(xb, b, x, j, per)
            f = m * _grad_factor(c, r, h)
            sq += f * f * r * r
        out[b] = sq


@njit(**PARALLEL)
def wall_density(x, xb, bf_start, bf_idx, m, h, W, period, rho_static, out):
    """Density of wall particles [kg/m^3]: rho_static_b (wall-wall part) + sum_j m W_bj."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    c = kernel_coefficients(W, W, h)
    for b in prange(xb.shape[0]):
        acc = rho_static[b]
        for s in range(np.uint64(bf_start[b]), np.uint64(bf_start[b + 1])):
            j = np.uint64(bf_idx[s])
            dx, dy, dz, r = pair_vector(xb, b, x, j, per)
            acc += m * kernel_pair(c, r)[0]
        out[b] = acc
