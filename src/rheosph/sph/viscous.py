"""Viscous operators beyond the pair Laplacian itself (``sph.laplacian_viscous_accel``): the
shear rate that feeds mu(gamma_dot), renormalised so that it is exact for linear fields at
walls and free surfaces; the Laplacian's per-particle normalisation on the present
arrangement; the exact Jacobi diagonal of the implicit matrix (issue 13; docs/method.md).
"""

import numpy as np
from numba import njit, prange

from .._numba import DEVICE, PARALLEL
from .operators import (MORRIS_EPS, morris_pair_factor, morris_pair_weight, morris_wall_weight, pair_offset,
                        periodic_lengths, strain_norm, strain_of_gradient, wall_beta, wall_frame,
                        wall_relative_velocity)
from .wall_pressure import divergence_wall_pairs, divergence_wall_row


@njit(**DEVICE)
def _accumulate(acc, u0, u1, u2, f, dx, dy, dz):
    """One pair's share of G = sum u (x) (f x_ij) (9 entries, row by row) and of the upper
    triangle of M = sum (x_j - x_i) (x) (f x_ij) (m00, m01, m02, m11, m12, m22), f = V dW/r;
    ``acc`` and the result are those 15 numbers (scalars: no array per particle)."""
    return _gradient_terms(acc, u0, u1, u2, f * dx, f * dy, f * dz, dx, dy, dz)


@njit(**DEVICE)
def _gradient_terms(acc, u0, u1, u2, gw0, gw1, gw2, dx, dy, dz):
    """``_accumulate`` from V gradW_ij = (gw0, gw1, gw2) and x_ij = (dx, dy, dz) as given:
    G += u (x) V gradW, M -= x_ij (x) V gradW (the stored-gradient form passes x_ij = g / f)."""
    return (acc[0] + u0 * gw0, acc[1] + u0 * gw1, acc[2] + u0 * gw2,
            acc[3] + u1 * gw0, acc[4] + u1 * gw1, acc[5] + u1 * gw2,
            acc[6] + u2 * gw0, acc[7] + u2 * gw1, acc[8] + u2 * gw2,
            acc[9] - dx * gw0, acc[10] - dx * gw1, acc[11] - dx * gw2,
            acc[12] - dy * gw1, acc[13] - dy * gw2, acc[14] - dz * gw2)


def corrected_shear_rate(x, v, rho, xb, vb, wb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, psi_b, vol_b, wall,
                         period, correct, out, grad, face):
    """Shear rate gamma_dot = sqrt(gamma : gamma), gamma = grad v + grad v^T [1/s], into ``out``
    (N,), from a velocity gradient that is exact for linear fields at walls and free surfaces:

        G_i = sum_j V_j (v_j - v_i) (x) gradW_ij,   M_i = sum_j V_j (x_j - x_i) (x) gradW_ij,
        grad v_i = G_i M_i^-1   (``correct``; kernel-gradient renormalisation, Bonet & Lok 1999),

    the sums running over the fluid neighbours and the wall particles. A wall particle
    carries the velocity that puts the no-slip point on the wall face: the wall's velocity
    at the no-slip point (``sph.wall_surface_velocity`` from ``vb`` and the angular velocity ``wb``)
    minus the tangential part of v_i - vb extrapolated by distance (beta_ib - 1 times it,
    ``sph.wall_beta``; ``face`` as in ``sph.laplacian_viscous_accel``, <= 0: mirrored),
    scaled by ``wall``. Where M_i is
    near-singular (fewer than a plane of neighbours) the uncorrected G_i is used.
    ``grad`` (N, 9) receives grad v row by row (grad[i, 3 c + d] = d v_c / d x_d) unless it
    has no rows.
    """
    divergence_and_shear_rate(x, v, rho, xb, vb, wb, ff_start, ff_idx, ff_f, _NO_GRADIENTS, fb_start, fb_idx, fb_f, m,
                              psi_b, vol_b, wall, period, correct, out, grad, face, _NO_ROWS, _NO_LIST, _NO_PAIRS,
                              _NO_FACTORS, _NO_ROWS, _NO_ROWS, 0.0, 0.0, 0.0)


#: the divergence arguments of ``divergence_and_shear_rate`` when only the shear rate is wanted
_NO_ROWS = np.zeros(0)
_NO_LIST = np.zeros(1, dtype=np.int64)
_NO_PAIRS = np.zeros(0, dtype=np.int32)
_NO_FACTORS = np.zeros(0, dtype=np.float32)
_NO_GRADIENTS = np.zeros((3, 0), dtype=np.float32)


@njit(**PARALLEL)
def divergence_and_shear_rate(x, v, rho, xb, vb, wb, ff_start, ff_idx, ff_f, ff_g, fb_start, fb_idx, fb_f, m, psi_b,
                              vol_b, wall, period, correct, out, grad, face, div, bf_start, bf_idx, bf_f, div_b, scale, h,
                              rho0, fallback):
    """``corrected_shear_rate`` (all arguments the same) and, in the same traversal of the
    pairs, the pressure solve's divergence D v [kg/(m^3 s)] as
    ``sph.wall_pressure.divergence_all`` gives it: the fluid rows into ``div`` (N,; no rows:
    no divergence) and, from the wall-fluid lists ``bf_*``, the wall rows into ``div_b``
    (Nb,). Both read the pair's offset, factor and v_j, so the step's first divergence
    evaluation and the velocity gradient of the same velocity cost one sweep (on the paper's
    column 0.71-0.73 ms against 1.01-1.09 ms for the two kernels, 2 threads). ``ff_g`` (3,
    pairs): the fluid pairs' stored gradients g = f x_ij, from which their terms then come
    without the neighbours' positions (the offset in M's term as x_ij = g / f); no columns:
    from the factors and positions. ``scale`` (N,; no rows: not computed): also the pair
    Laplacian's local normalisation s_i of ``laplacian_local_scale`` (support ``h`` [m],
    ``rho0`` [kg/m^3] and ``fallback`` as there; from the stored gradients, the same sums as
    ``laplacian_local_scale_transpose``'s to rounding), which depends on the positions and
    densities only, so that the sweep after mu is known needs the neighbours' stress alone
    (``transpose_stress_packed``); from the stored gradients' fourth row, the pairs'
    geometric Morris weights, where ``ff_g`` has one (``within_support``)."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    rows = div.shape[0] > 0
    stored = ff_g.shape[1] != 0
    scaled = scale.shape[0] > 0
    weighed = ff_g.shape[0] > 3
    eps2 = MORRIS_EPS * h * h
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        acc = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        d = 0.0
        sw = 0.0  # the local normalisation's sum
        if stored:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                u0 = v[j, 0] - vi0
                u1 = v[j, 1] - vi1
                u2 = v[j, 2] - vi2
                g0 = np.float64(ff_g[0, s])
                g1 = np.float64(ff_g[1, s])
                g2 = np.float64(ff_g[2, s])
                if rows:
                    d -= u0 * g0 + u1 * g1 + u2 * g2
                f = np.float64(ff_f[s])
                inv = 1.0 / f if f != 0.0 else 0.0  # x_ij = g / f (0 where f is: no term)
                vol = m / rho[j]
                if scaled:
                    # laplacian_local_scale's term f r^4 / (r^2 + eps2), r^2 = |g|^2 / f^2
                    r2 = (g0 * g0 + g1 * g1 + g2 * g2) * inv * inv
                    wg = np.float64(ff_g[3, s]) if weighed else f * r2 / (r2 + eps2)
                    sw -= vol * wg * r2
                acc = _gradient_terms(acc, u0, u1, u2, vol * g0, vol * g1, vol * g2, g0 * inv, g1 * inv, g2 * inv)
        else:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
                u0 = v[j, 0] - vi0
                u1 = v[j, 1] - vi1
                u2 = v[j, 2] - vi2
                f = ff_f[s]
                if rows:
                    d -= f * (u0 * dx + u1 * dy + u2 * dz)
                if scaled:
                    sw = _scale_pair(sw, xi0, xi1, xi2, x, j, m / rho[j], f, per, eps2)
                acc = _accumulate(acc, u0, u1, u2, m / rho[j] * f, dx, dy, dz)
        if scaled:
            scale[i] = fallback if rho[i] < LOCAL_SCALE_MIN_DENSITY * rho0 else \
                _scale_finish(sw, x, xb, fb_start, fb_idx, fb_f, vol_b, i, per, eps2, fallback)
        if rows:
            div[i] = divergence_wall_pairs(m * d, xi0, xi1, xi2, vi0, vi1, vi2, xb, fb_start, fb_idx, fb_f, psi_b, i,
                                           per)
        acc = _wall_gradient_sums(acc, i, xi0, xi1, xi2, vi0, vi1, vi2, xb, vb, wb, fb_start, fb_idx, fb_f, psi_b,
                                  vol_b, wall, per, face)
        out[i] = _gradient_finish(acc, i, correct, grad)
    for b in prange(div_b.shape[0]):
        div_b[b] = divergence_wall_row(x, v, xb, bf_start, bf_idx, bf_f, m, b, per)


@njit(**DEVICE)
def _wall_gradient_sums(acc, i, xi0, xi1, xi2, vi0, vi1, vi2, xb, vb, wb, fb_start, fb_idx, fb_f, psi_b, vol_b, wall,
                        per, face):
    """``acc`` (the 15 sums of ``_accumulate``) with fluid particle i's wall pairs added, their
    velocity extrapolated as ``corrected_shear_rate`` says (nothing when ``wall`` is 0)."""
    if wall != 0.0 and fb_start[i + 1] > fb_start[i]:
        nx, ny, nz, d_i = wall_frame(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per, face)
        for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
            b = np.uint64(fb_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
            f = wall * vol_b[b] * fb_f[s]
            # v_b - v_i = -(beta (v_i - v_w)_t + (v_i - v_w)_n n)
            u0, u1, u2 = wall_relative_velocity(vi0, vi1, vi2, vb, wb, b, dx, dy, dz, nx, ny, nz, d_i)
            acc = _accumulate(acc, -u0, -u1, -u2, f, dx, dy, dz)
    return acc


@njit(**DEVICE)
def _gradient_finish(acc, i, correct, grad):
    """gamma_dot_i [1/s] of ``corrected_shear_rate`` from the 15 sums ``acc`` (G M^-1 with
    ``correct``), with grad v_i written into ``grad[i]`` when ``grad`` has rows."""
    g00, g01, g02, g10, g11, g12, g20, g21, g22, m00, m01, m02, m11, m12, m22 = acc
    if correct:
        # symmetric M: its inverse by cofactors, and grad v = G M^-1
        c00 = m11 * m22 - m12 * m12
        c01 = m02 * m12 - m01 * m22
        c02 = m01 * m12 - m02 * m11
        det = m00 * c00 + m01 * c01 + m02 * c02
        if det > 0.05:  # a full neighbourhood has det 1; a lone particle near 0
            inv = 1.0 / det
            i00 = c00 * inv
            i01 = c01 * inv
            i02 = c02 * inv
            i11 = (m00 * m22 - m02 * m02) * inv
            i12 = (m01 * m02 - m00 * m12) * inv
            i22 = (m00 * m11 - m01 * m01) * inv
            g00, g01, g02 = g00 * i00 + g01 * i01 + g02 * i02, g00 * i01 + g01 * i11 + g02 * i12, \
                g00 * i02 + g01 * i12 + g02 * i22
            g10, g11, g12 = g10 * i00 + g11 * i01 + g12 * i02, g10 * i01 + g11 * i11 + g12 * i12, \
                g10 * i02 + g11 * i12 + g12 * i22
            g20, g21, g22 = g20 * i00 + g21 * i01 + g22 * i02, g20 * i01 + g21 * i11 + g22 * i12, \
                g20 * i02 + g21 * i12 + g22 * i22
    # g_cd ~ d v_c / d x_d
    if grad.shape[0] > 0:
        grad[i, 0] = g00
        grad[i, 1] = g01
        grad[i, 2] = g02
        grad[i, 3] = g10
        grad[i, 4] = g11
        grad[i, 5] = g12
        grad[i, 6] = g20
        grad[i, 7] = g21
        grad[i, 8] = g22
    e0, e1, e2, e3, e4, e5 = strain_of_gradient(g00, g01, g02, g10, g11, g12, g20, g21, g22)
    return strain_norm(e0, e1, e2, e3, e4, e5)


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
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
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
            j = np.uint64(ff_idx[s])
            acc = _scale_pair(acc, xi0, xi1, xi2, x, j, m / rho[j], ff_f[s], per, eps2)
        out[i] = _scale_finish(acc, x, xb, fb_start, fb_idx, fb_f, vol_b, i, per, eps2, fallback)


@njit(**DEVICE)
def _scale_pair(acc, xi0, xi1, xi2, y, j, vol, f, per, eps2):
    """acc - V_j (dW/r) r^4 / (r^2 + eps2): neighbour j's (at ``y[j]``, volume ``vol``, factor
    ``f``) term of the sum behind ``laplacian_local_scale``."""
    dx, dy, dz = pair_offset(xi0, xi1, xi2, y, j, per)
    r2 = dx * dx + dy * dy + dz * dz
    return acc - vol * f * r2 * r2 / (r2 + eps2)


@njit(**DEVICE)
def _scale_finish(acc, x, xb, fb_start, fb_idx, fb_f, vol_b, i, per, eps2, fallback):
    """s_i of ``laplacian_local_scale`` from the fluid pairs' sum ``acc``: the wall terms
    added, then 3 / sum (``fallback`` where the sum is not positive)."""
    for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
        b = np.uint64(fb_idx[s])
        acc = _scale_pair(acc, x[i, 0], x[i, 1], x[i, 2], xb, b, vol_b[b], fb_f[s], per, eps2)
    return 3.0 / acc if acc > 0.0 else fallback


@njit(**PARALLEL)
def laplacian_local_scale_transpose(x, rho, mu, grad, xb, ff_start, ff_idx, ff_f, ff_g, fb_start, fb_idx, fb_f, m,
                                    vol_b, h, period, rho0, fallback, out, acc_t):
    """``laplacian_local_scale`` into ``out`` and ``transpose_stress_accel`` of ``grad`` (N, 9)
    and ``mu`` into ``acc_t`` (N, 3) [m/s^2] in one traversal of the pairs (the same device
    functions as those two kernels: the explicit step's sweep, and the implicit solve's
    where the step's first sweep did not compute the normalisation). ``ff_g``
    (3, pairs): the fluid pairs' stored gradients, from which the fluid pairs' terms then come
    without the neighbours' positions (``stored_pair_terms``); no columns: from the factors
    and positions."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    eps2 = MORRIS_EPS * h * h
    stored = ff_g.shape[1] != 0
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        acc = 0.0
        t = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if stored:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                vol = m / rho[j]
                w4, g0, g1, g2 = stored_pair_terms(ff_f, ff_g, s, eps2)
                acc -= vol * w4
                t = transpose_stress_terms(t, mu[j], grad, j, vol * g0, vol * g1, vol * g2)
        else:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                acc = _scale_pair(acc, xi0, xi1, xi2, x, j, m / rho[j], ff_f[s], per, eps2)
                t = transpose_stress_pair(xi0, xi1, xi2, x, rho, mu, grad, j, m, ff_f, s, per, t)
        acc_t[i, 0], acc_t[i, 1], acc_t[i, 2] = transpose_stress_finish(t, i, mu, rho, grad)
        out[i] = fallback if rho[i] < LOCAL_SCALE_MIN_DENSITY * rho0 else \
            _scale_finish(acc, x, xb, fb_start, fb_idx, fb_f, vol_b, i, per, eps2, fallback)


@njit(**DEVICE)
def transpose_stress_pair(xi0, xi1, xi2, x, rho, mu, grad, j, m, ff_f, s, per, acc):
    """Fluid neighbour j's share of ``transpose_stress_accel`` for i at ``xi0, xi1, xi2``, added
    to ``acc`` (six sums, returned): V_j T_j,al gradW_ij,a [Pa/m] (three, l = 0, 1, 2) and
    V_j gradW_ij [1/m] (three), T_al = mu grad[3 a + l]. ``transpose_stress_finish`` turns them
    into the difference form sum_j V_j (T_j - T_i)_al gradW_ij,a: row i's own tensor enters
    once per particle, not once per pair. (In a sweep that also stores per pair, LLVM did not
    hoist row i's nine loads out of the pair loop: the sweep that stored the matrix and
    summed this term took 1.58-1.66 ms on the paper's column with the difference form per
    pair, 1.29-1.42 ms with this one; docs/performance.md.)"""
    dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
    f = m / rho[j] * ff_f[s]
    fm = f * mu[j]
    gx = f * dx
    gy = f * dy
    gz = f * dz
    return (acc[0] + fm * (grad[j, 0] * dx + grad[j, 3] * dy + grad[j, 6] * dz),
            acc[1] + fm * (grad[j, 1] * dx + grad[j, 4] * dy + grad[j, 7] * dz),
            acc[2] + fm * (grad[j, 2] * dx + grad[j, 5] * dy + grad[j, 8] * dz),
            acc[3] + gx, acc[4] + gy, acc[5] + gz)


@njit(**DEVICE)
def transpose_stress_terms(acc, mu_j, grad, j, gx, gy, gz):
    """``transpose_stress_pair`` from V_j gradW_ij = (gx, gy, gz) [1/m] and mu_j [Pa s] as
    given: the stored-gradient form, without the pair offset."""
    return (acc[0] + mu_j * (grad[j, 0] * gx + grad[j, 3] * gy + grad[j, 6] * gz),
            acc[1] + mu_j * (grad[j, 1] * gx + grad[j, 4] * gy + grad[j, 7] * gz),
            acc[2] + mu_j * (grad[j, 2] * gx + grad[j, 5] * gy + grad[j, 8] * gz),
            acc[3] + gx, acc[4] + gy, acc[5] + gz)


@njit(**DEVICE)
def stored_pair_terms(ff_f, ff_g, s, eps2):
    """``(w4, g0, g1, g2)`` of the fluid pair in slot s from its stored gradient g = f x_ij
    (``ff_g``, float32) and factor f = dW/r (``ff_f``): w4 = f r^4 / (r^2 + eps2) [1/m], the
    pair's term of ``laplacian_local_scale`` without V_j (``_scale_pair``), with r^2 = |g|^2 /
    f^2, so w4 = |g|^4 / (f (|g|^2 + eps2 f^2)) without the positions (0 for a pair whose
    factor is 0: r = h), and g itself. w4 comes out of the rounding of g (float32: 1e-7
    relative) and is the same for ij and ji (``laplacian_local_scale_transpose``)."""
    f = np.float64(ff_f[s])
    g0 = np.float64(ff_g[0, s])
    g1 = np.float64(ff_g[1, s])
    g2 = np.float64(ff_g[2, s])
    gg = g0 * g0 + g1 * g1 + g2 * g2
    den = f * (gg + eps2 * f * f)
    w4 = gg * gg / den if den != 0.0 else 0.0
    return w4, g0, g1, g2


@njit(**DEVICE)
def transpose_stress_finish(acc, i, mu, rho, grad):
    """a_i [m/s^2] of ``transpose_stress_accel`` from the six sums of ``transpose_stress_pair``:
    (sum_j V_j T_j gradW_ij - T_i sum_j V_j gradW_ij) / rho_i."""
    mu_i = mu[i]
    sx = mu_i * acc[3]
    sy = mu_i * acc[4]
    sz = mu_i * acc[5]
    inv = 1.0 / rho[i]
    return ((acc[0] - (grad[i, 0] * sx + grad[i, 3] * sy + grad[i, 6] * sz)) * inv,
            (acc[1] - (grad[i, 1] * sx + grad[i, 4] * sy + grad[i, 7] * sz)) * inv,
            (acc[2] - (grad[i, 2] * sx + grad[i, 5] * sy + grad[i, 8] * sz)) * inv)


@njit(**PARALLEL)
def laplacian_assemble(x, rho, mu, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, psi_b, wall, h, period, dt,
                       scale, face, weight, wall_coef, out, pair_w):
    """The implicit matrix A = I - dt L_mu of ``sph.laplacian_viscous_accel`` with static walls,
    stored for ``laplacian_apply``, and its Jacobi diagonal, from the same device functions
    (``sph.operators.morris_pair_weight``, ``morris_wall_weight``):

    * ``weight[s]`` (float32, one per fluid pair slot of ``ff_idx``): w_ij < 0 [1/s];
    * ``wall_coef`` (N, 5): (sum_b w_ib beta_ib, sum_b w_ib (beta_ib - 1), n) with n the wall
      normal at i, so that the wall term of a_i is WB v_i - WN (v_i . n) n (the tangential
      velocity extrapolated to the face: beta v_i - (beta - 1) (v_i . n) n per wall particle);
      zeros without walls or with ``wall`` = 0;
    * ``out`` (N, 3): diag(A) [1] per component, 1 - dt [sum_j w_ij + WB - WN n_c^2].

    ``face`` [m], ``scale`` and the rest as in ``sph.laplacian_viscous_accel``; ``dt`` [s]. The
    weights are symmetric (w_ij and w_ji come from the same arithmetic), so A stays symmetric
    in float32; their rounding (1e-7 relative) is far below any CG tolerance. Storing them makes
    each application of A a gather of v_j and one weight per pair instead of the weight's six
    loads and its arithmetic. Applying A to the solve's first two vectors in this sweep as
    well was slower than applying A to them after it (2.2 against 1.1 + 0.8 ms on the
    paper's column, in one process: the extra sums and branches in the pair loop cost more
    than a second traversal). ``pair_w`` (float32, per fluid pair slot; no rows: not given):
    the pairs' geometric weights f r^2 / (r^2 + eps2), stored with their gradients
    (``within_support``), which then replace the pair offsets and the division
    (``morris_pair_weight``'s arithmetic otherwise): the sweep gathers no neighbour position.
    (Computing r^2 = |g|^2 / f^2 from the stored gradients in this sweep itself was slower
    than the positions: the paper's column 0.52-0.72 against 0.40-0.55 ms, the 27k viscous
    dam break 1.21-1.24 against 0.88-0.89 ms, docs/performance.md.)"""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    eps2 = MORRIS_EPS * h * h
    given = pair_w.shape[0] > 0
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        mu_i = mu[i]
        rho_i = rho[i]
        s_i = scale[i]
        acc = 0.0
        if given:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                # morris_pair_weight with its geometry given (symmetric in i and j)
                w = morris_pair_factor(s_i, scale[j], mu_i, mu[j], rho_i, rho[j], m) * np.float64(pair_w[s])
                weight[s] = w
                acc += w
        else:
            for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
                j = np.uint64(ff_idx[s])
                w = morris_pair_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, x, scale, mu, rho, j, m, ff_f, s, per, eps2)
                weight[s] = w
                acc += w
        wb = 0.0  # sum_b w_ib beta_ib
        wn = 0.0  # sum_b w_ib (beta_ib - 1)
        nx = 0.0
        ny = 0.0
        nz = 0.0
        if wall != 0.0 and fb_start[i + 1] > fb_start[i]:
            nx, ny, nz, d_i = wall_frame(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per, face)
            for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
                w, dx, dy, dz = morris_wall_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, xb, psi_b, np.uint64(fb_idx[s]),
                                                   wall, fb_f, s, per, eps2)
                beta = wall_beta(dx, dy, dz, nx, ny, nz, d_i)
                wb += w * beta
                wn += w * (beta - 1.0)
        wall_coef[i, 0] = wb
        wall_coef[i, 1] = wn
        wall_coef[i, 2] = nx
        wall_coef[i, 3] = ny
        wall_coef[i, 4] = nz
        out[i, 0] = 1.0 - dt * (acc + wb - wn * nx * nx)
        out[i, 1] = 1.0 - dt * (acc + wb - wn * ny * ny)
        out[i, 2] = 1.0 - dt * (acc + wb - wn * nz * nz)


@njit(**DEVICE)
def _apply_row(u, i, ff_start, ff_idx, weight, wall_coef, dt):
    """Row i of A u (``laplacian_apply``)."""
    ui0 = u[i, 0]
    ui1 = u[i, 1]
    ui2 = u[i, 2]
    ax = 0.0
    ay = 0.0
    az = 0.0
    for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
        j = np.uint64(ff_idx[s])
        w = np.float64(weight[s])
        ax += w * (ui0 - u[j, 0])
        ay += w * (ui1 - u[j, 1])
        az += w * (ui2 - u[j, 2])
    wb = wall_coef[i, 0]
    wn = wall_coef[i, 1] * (ui0 * wall_coef[i, 2] + ui1 * wall_coef[i, 3] + ui2 * wall_coef[i, 4])
    return (ui0 - dt * (ax + wb * ui0 - wn * wall_coef[i, 2]), ui1 - dt * (ay + wb * ui1 - wn * wall_coef[i, 3]),
            ui2 - dt * (az + wb * ui2 - wn * wall_coef[i, 4]))


@njit(**PARALLEL)
def laplacian_apply(u, ff_start, ff_idx, weight, wall_coef, dt, out):
    """A u = u - dt L_mu u [m/s] into ``out`` (N, 3) from the matrix that ``laplacian_assemble``
    stored (``weight``, ``wall_coef``): a_i = sum_j w_ij (u_i - u_j) + WB u_i - WN (u_i . n) n,
    the same operator as ``sph.laplacian_viscous_accel`` with static walls, at a gather of u_j
    and one float32 weight per pair."""
    for i in prange(u.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _apply_row(u, i, ff_start, ff_idx, weight, wall_coef, dt)


#: the columns of a particle's row in the work array of ``transpose_stress_packed``: the three
#: rows a of V mu grad v (V mu d v_a / d x_l, l = 0, 1, 2), each followed by V [m^3]
PACKED_COLUMNS = 12


@njit(**PARALLEL)
def transpose_stress_packed(rho, mu, grad, ff_start, ff_idx, ff_g, m, work, out):
    """``transpose_stress_accel`` [m/s^2] into ``out`` (N, 3) from the fluid pairs' stored
    gradients ``ff_g`` (3, pairs; ``within_support``), without the positions: each particle's
    V_j mu_j grad v_j and V_j are first written into one row of ``work`` (N,
    ``PACKED_COLUMNS``), and a pair's term is then three rows of four contiguous doubles,
    sum_a g_a (V mu grad v)_j[a, :] and V_j g, loaded together.

    The pair loop runs until the row's end or an index below 0 (there is none): a loop whose
    exit depends on loaded data is not vectorised across pairs, so LLVM does not gather the
    neighbour's ten numbers one lane at a time (ten gathers a pair); the terms of one pair are
    vectorised instead. On the paper's column (2 threads, one process, medians of 40 calls,
    interleaved) the sweep with its packing took 0.95-0.99 ms against 1.28-1.50 ms for the
    same sums vectorised across pairs and 1.60 ms for those over the packed rows."""
    n = rho.shape[0]
    for j in prange(n):
        vol = m / rho[j]
        vm = vol * mu[j]
        for a in range(3):
            work[j, 4 * a] = vm * grad[j, 3 * a]
            work[j, 4 * a + 1] = vm * grad[j, 3 * a + 1]
            work[j, 4 * a + 2] = vm * grad[j, 3 * a + 2]
            work[j, 4 * a + 3] = vol
    for i in prange(n):
        y0 = 0.0
        y1 = 0.0
        y2 = 0.0
        z0 = 0.0
        z1 = 0.0
        z2 = 0.0
        s = np.int64(ff_start[i])
        end = np.int64(ff_start[i + 1])
        while s < end and ff_idx[s] >= 0:
            j = ff_idx[s]
            gx = np.float64(ff_g[0, s])
            gy = np.float64(ff_g[1, s])
            gz = np.float64(ff_g[2, s])
            y0 += gx * work[j, 0] + gy * work[j, 4] + gz * work[j, 8]
            y1 += gx * work[j, 1] + gy * work[j, 5] + gz * work[j, 9]
            y2 += gx * work[j, 2] + gy * work[j, 6] + gz * work[j, 10]
            vol = work[j, 3]
            z0 += vol * gx
            z1 += vol * gy
            z2 += vol * gz
            s += 1
        out[i, 0], out[i, 1], out[i, 2] = transpose_stress_finish((y0, y1, y2, z0, z1, z2), i, mu, rho, grad)


@njit(**PARALLEL)
def transpose_stress_accel(x, rho, mu, grad, ff_start, ff_idx, ff_f, m, period, out):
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
    varies across a curved flow."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    for i in prange(x.shape[0]):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        t = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            t = transpose_stress_pair(xi0, xi1, xi2, x, rho, mu, grad, np.uint64(ff_idx[s]), m, ff_f, s, per, t)
        out[i, 0], out[i, 1], out[i, 2] = transpose_stress_finish(t, i, mu, rho, grad)
