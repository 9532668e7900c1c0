"""Density, pressure and viscous operators (gather form, Numba parallel drivers).

See ``rheosph.sph`` for the argument conventions. Boundary particles follow
Akinci et al. 2012: a boundary particle b carries the "mass" psi_b = rho0 V_b
with V_b = 1 / sum_k W_bk over boundary neighbours k.
"""

import math

import numpy as np
from numba import njit, prange
from numba.core import types
from numba.extending import overload

from .._numba import DEVICE, DEVICE_OVERLOAD, PARALLEL
from ..kernels import kernel_coefficients, kernel_derivative, kernel_pair, kernel_value


def periodic_lengths(period):
    """The periodic lengths a kernel's pair loop takes: ``None`` where the domain has no
    periodic axis (the step then passes None), else the (3,) lengths [m] as a tuple (0 on
    open axes; a tuple, so that no array is reference-counted per pair). In a kernel the
    implementation is chosen by the argument's type, as for ``pair_offset``."""
    return None if period is None else (float(period[0]), float(period[1]), float(period[2]))


def pair_offset(xi0, xi1, xi2, y, j, period):
    """(dx, dy, dz) of x_i - y_j for x_i given by its coordinates, minimum image on periodic axes.

    ``period``: (3,) lengths [m], 0 on open axes (an array or a tuple), or ``None`` for a
    domain without periodic axes. In a kernel the function is chosen by the type of
    ``period`` when the kernel compiles: with None, the pair loops carry no test of the
    axes (what that saves: docs/performance.md, "Measurements behind code choices")."""
    dx = xi0 - y[j, 0]
    dy = xi1 - y[j, 1]
    dz = xi2 - y[j, 2]
    if period is not None:
        dx, dy, dz = _minimum_image(dx, dy, dz, period)
    return dx, dy, dz


def _minimum_image(dx, dy, dz, period):
    if period[0] > 0.0:
        dx -= period[0] * math.floor(dx / period[0] + 0.5)
    if period[1] > 0.0:
        dy -= period[1] * math.floor(dy / period[1] + 0.5)
    if period[2] > 0.0:
        dz -= period[2] * math.floor(dz / period[2] + 0.5)
    return dx, dy, dz


_minimum_image_nb = njit(**DEVICE)(_minimum_image)


@overload(periodic_lengths, **DEVICE_OVERLOAD)
def _periodic_lengths_nb(period):
    if isinstance(period, types.NoneType):
        return lambda period: None
    return lambda period: (period[0], period[1], period[2])


@overload(pair_offset, **DEVICE_OVERLOAD)
def _pair_offset_nb(xi0, xi1, xi2, y, j, period):
    if isinstance(period, types.NoneType):
        def open_axes(xi0, xi1, xi2, y, j, period):
            return xi0 - y[j, 0], xi1 - y[j, 1], xi2 - y[j, 2]
        return open_axes

    def tested_axes(xi0, xi1, xi2, y, j, period):
        return _minimum_image_nb(xi0 - y[j, 0], xi1 - y[j, 1], xi2 - y[j, 2], period)
    return tested_axes


@njit(**DEVICE)
def pair_vector(x, i, y, j, period):
    """Return (dx, dy, dz, r) of x_i - y_j with the minimum image on periodic axes."""
    dx, dy, dz = pair_offset(x[i, 0], x[i, 1], x[i, 2], y, j, period)
    return dx, dy, dz, math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(**DEVICE)
def wall_normal(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per):
    """Unit normal at fluid particle i pointing away from the walls (sum_b psi_b gradW_ib,
    normalised); (0, 0, 0) without wall neighbours."""
    nx = 0.0
    ny = 0.0
    nz = 0.0
    for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
        b = np.uint64(fb_idx[s])
        dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
        f = psi_b[b] * fb_f[s]
        nx += f * dx
        ny += f * dy
        nz += f * dz
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if nn > 0.0:
        return -nx / nn, -ny / nn, -nz / nn
    return 0.0, 0.0, 0.0


#: the largest wall factor beta_ib of the distance extrapolation (``wall_beta``); a fluid particle
#: closer to the wall face than 1 / (BETA_MAX - 1) of the wall particle's depth behind it
#: takes this one, so that a particle that reaches the face does not stiffen the wall term
#: without bound (Morris et al. 1997 cap it at 1.5 for their explicit step; the lattice wall
#: of the first fluid layer needs 2, and the second wall layer seen from a particle that sits
#: closer to a curved wall than the lattice's half spacing needs about 5)
BETA_MAX = 6.0


@njit(**DEVICE)
def wall_face_distance(xi0, xi1, xi2, xb, fb_start, fb_idx, i, per, nx, ny, nz, face):
    """Distance d_i [m] of fluid particle i from the wall face along the wall normal n (pointing
    into the fluid): min_b (x_i - x_b) . n - ``face``, the face lying ``face`` [m] in front of
    the wall particles nearest to i (half a particle spacing: where the first fluid row of a
    lattice sits as far in front as the first wall layer lies behind). Floored at
    min_b (x_i - x_b) . n / BETA_MAX. 0 when ``face`` <= 0 (the mirror, ``wall_beta``)."""
    if face <= 0.0:
        return 0.0
    dmin = 1e300
    for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
        dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, np.uint64(fb_idx[s]), per)
        off = dx * nx + dy * ny + dz * nz
        if off < dmin:
            dmin = off
    return max(dmin - face, dmin / BETA_MAX)


@njit(**DEVICE)
def wall_frame(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per, face):
    """(nx, ny, nz, d_i) at fluid particle i: the unit wall normal (``wall_normal``) and the
    distance from the wall face along it (``wall_face_distance``), what every wall term of
    the viscous operators needs before its loop over the wall neighbours."""
    nx, ny, nz = wall_normal(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per)
    return nx, ny, nz, wall_face_distance(xi0, xi1, xi2, xb, fb_start, fb_idx, i, per, nx, ny, nz, face)


@njit(**DEVICE)
def wall_beta(dx, dy, dz, nx, ny, nz, d_i):
    """Wall factor beta_ib [1] of the tangential velocity relative to the wall: v_i - v_b =
    beta (v_i - v_w)_t, the linear extrapolation of Morris, Fox & Zhu 1997 with the no-slip
    point on the wall face, beta = 1 + d_b / d_i = ((x_i - x_b) . n) / d_i (d_b the wall
    particle's depth behind the face); 2 (the mirror) when ``d_i`` <= 0 marks it unused.
    Clamped to [1, BETA_MAX]."""
    if d_i <= 0.0:
        return 2.0
    beta = (dx * nx + dy * ny + dz * nz) / d_i
    if beta > BETA_MAX:
        return BETA_MAX
    if beta < 1.0:
        return 1.0
    return beta


@njit(**DEVICE)
def wall_surface_velocity(vb, wb, b, dx, dy, dz, nx, ny, nz, d_i):
    """Velocity [m/s] of the wall's surface at the no-slip point of fluid particle i, the foot
    x_i - d_i n on the wall face, for a wall particle b of a rigidly moving wall: v_w = vb_b +
    wb_b x (x_foot - x_b), with (dx, dy, dz) = x_i - x_b, vb the surface velocity at x_b and wb
    the wall's angular velocity vector [rad/s]. A turning wall's particles lie behind its face, at
    a smaller (or larger) radius than the face: their own velocity vb_b = omega x (x_b - c) is
    slower than the face's by omega times their depth. ``d_i`` <= 0 (the mirror): vb_b."""
    if d_i <= 0.0:
        return vb[b, 0], vb[b, 1], vb[b, 2]
    o0 = dx - d_i * nx
    o1 = dy - d_i * ny
    o2 = dz - d_i * nz
    return (vb[b, 0] + wb[b, 1] * o2 - wb[b, 2] * o1, vb[b, 1] + wb[b, 2] * o0 - wb[b, 0] * o2,
            vb[b, 2] + wb[b, 0] * o1 - wb[b, 1] * o0)


@njit(**DEVICE)
def wall_relative_velocity(vi0, vi1, vi2, vb, wb, b, dx, dy, dz, nx, ny, nz, d_i):
    """v_i - v_b [m/s] for wall particle b as the no-slip wall term sees it: with r = v_i - v_w
    (v_w the wall's surface velocity at the no-slip point, ``wall_surface_velocity``), the
    tangential part extrapolated (beta_ib, ``wall_beta``) and the normal part not (the
    pressure handles the normal motion): beta r - (beta - 1) (r . n) n."""
    beta = wall_beta(dx, dy, dz, nx, ny, nz, d_i)
    vw0, vw1, vw2 = wall_surface_velocity(vb, wb, b, dx, dy, dz, nx, ny, nz, d_i)
    r0 = vi0 - vw0
    r1 = vi1 - vw1
    r2 = vi2 - vw2
    rn = (beta - 1.0) * (r0 * nx + r1 * ny + r2 * nz)
    return beta * r0 - rn * nx, beta * r1 - rn * ny, beta * r2 - rn * nz


@njit(**PARALLEL)
def _pair_factors(xq, start, idx, xs, h, dW, period, out):
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    c = kernel_coefficients(dW, dW, h)  # once per pass: no branch on the kernel per pair
    for i in prange(xq.shape[0]):
        xi0 = xq[i, 0]  # held in registers: the stores to out may alias xq for all Numba knows
        xi1 = xq[i, 1]
        xi2 = xq[i, 2]
        for s in range(np.uint64(start[i]), np.uint64(start[i + 1])):
            dx, dy, dz = pair_offset(xi0, xi1, xi2, xs, np.uint64(idx[s]), per)
            out[s] = _grad_factor(c, math.sqrt(dx * dx + dy * dy + dz * dz), h)


@njit(**PARALLEL)
def _support_counts(x, start, idx, h, period, kept):
    """Per row, how many pairs of the lists lie within h (returned: the CSR start of the kept
    lists), and for each pair whether it does (``kept``, one bool per slot of ``idx``). The
    loop stores no index, so LLVM vectorises it; the distances are not computed again for
    the copy (``_support_filter``)."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    n = x.shape[0]
    h2 = h * h
    counts = np.empty(n + 1, dtype=np.int64)
    counts[0] = 0
    for i in prange(n):
        c = 0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        for s in range(np.uint64(start[i]), np.uint64(start[i + 1])):
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, np.uint64(idx[s]), per)
            inside = dx * dx + dy * dy + dz * dz < h2
            kept[s] = inside
            c += inside
        counts[i + 1] = c
    return np.cumsum(counts)


@njit(**PARALLEL)
def _support_filter(start, idx, kept, out_start, out_idx):
    """Copy the pairs marked in ``kept`` to ``out_idx`` at ``out_start``. Branch-free: each
    pair is written to the row's next free slot, which advances only for a kept pair (about
    one pair in four of a Verlet list is not, too irregular to predict)."""
    for i in prange(out_start.shape[0] - 1):
        q = out_start[i]
        end = out_start[i + 1]  # never write past the row: the next one may be another thread's
        for s in range(np.uint64(start[i]), np.uint64(start[i + 1])):
            if q < end:
                out_idx[q] = idx[s]
            q += kept[s]


@njit(**DEVICE)
def _support_row(x, start, idx, i, m, h, c, per, eps2, rho_self, out_f, out_g, store, weighed):
    """The pairs of row i for ``_support_sums``: their factors (and gradients, ``store``,
    and Morris weights, ``weighed``) written, and (rho_self + sum m W, sum m gradW,
    sum |m gradW|^2) returned. Called with constant flags, so each of the three loops it
    becomes touches only the arrays it writes: one loop that held the untaken rows' stores
    behind runtime flags kept them in LLVM's runtime overlap test, which failed where
    ``out_g`` has no columns or no fourth row, and that loop then ran scalar (docs/
    performance.md, "Measurements behind code choices")."""
    r_i = rho_self
    gx = 0.0
    gy = 0.0
    gz = 0.0
    sq = 0.0
    xi0 = x[i, 0]  # held in registers: the stores to out_f may alias x for all Numba knows
    xi1 = x[i, 1]
    xi2 = x[i, 2]
    for s in range(np.uint64(start[i]), np.uint64(start[i + 1])):
        dx, dy, dz = pair_offset(xi0, xi1, xi2, x, np.uint64(idx[s]), per)
        r2 = dx * dx + dy * dy + dz * dz
        w, f = _pair_terms(c, math.sqrt(r2), h)
        out_f[s] = f
        if store:
            out_g[0, s] = f * dx
            out_g[1, s] = f * dy
            out_g[2, s] = f * dz
            if weighed:
                out_g[3, s] = f * r2 / (r2 + eps2)
        r_i += m * w
        mf = m * f
        gx += mf * dx
        gy += mf * dy
        gz += mf * dz
        sq += mf * mf * r2
    return r_i, gx, gy, gz, sq


@njit(**PARALLEL)
def _support_sums(x, start, idx, m, h, W, dW, period, rho_self, out_f, out_g, rho, gsum):
    """Gradient factors (``out_f``, indexed like ``idx``), rho_i and the alpha sums of the
    pairs of the lists, all of them within the support; ``rho_self`` [kg/m^3] is added to
    every rho_i (m W(0) for lists without the self pair, else 0). ``out_g`` (3, pairs)
    float32: also the gradients gradW_ij [1/m^4] themselves; with no columns, not; (4,
    pairs): and in the fourth row the pair's geometric weight in the Morris Laplacian, f r^2 /
    (r^2 + MORRIS_EPS h^2) [1/m^3] (``morris_pair_weight``)."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    c = kernel_coefficients(W, dW, h)  # once per pass: no branch on the kernel per pair
    store = out_g.shape[1] != 0
    weighed = out_g.shape[0] > 3
    eps2 = MORRIS_EPS * h * h
    for i in prange(x.shape[0]):
        if weighed and store:
            r_i, gx, gy, gz, sq = _support_row(x, start, idx, i, m, h, c, per, eps2, rho_self, out_f, out_g,
                                               True, True)
        elif store:
            r_i, gx, gy, gz, sq = _support_row(x, start, idx, i, m, h, c, per, eps2, rho_self, out_f, out_g,
                                               True, False)
        else:
            r_i, gx, gy, gz, sq = _support_row(x, start, idx, i, m, h, c, per, eps2, rho_self, out_f, out_g,
                                               False, False)
        rho[i] = r_i
        gsum[i, 0] = gx
        gsum[i, 1] = gy
        gsum[i, 2] = gz
        gsum[i, 3] = sq


def within_support(x, start, idx, m, h, W, dW, period, exact=False, self_pair=True, gradient_pairs=0,
                   morris_weights=False):
    """Keep the pairs of the CSR lists ``(start, idx)`` (fluid-fluid, e.g. Verlet lists with
    a skin) that lie within the support ``h`` [m] now, with their gradient factors, and the
    fluid part of the density in the same pass.

    Returns ``(start, idx, factors, rho, gsum, gradients)``: the exact lists; dW(r)/r
    [1/m^5] (float32) of each kept pair, as ``grad_factors`` would compute them; rho_i =
    sum_j m W_ij [kg/m^3]; (N,4) sums (sum_j m gradW_ij, sum_j |m gradW_ij|^2) that
    ``density_alpha_walls`` completes into rho_i and alpha_i with the wall terms; and the
    kept pairs' kernel gradients gradW_ij = factor x_ij [1/m^4], (3, pairs) float32, when
    there are at most ``gradient_pairs`` kept pairs (else (3, 0): not stored); with
    ``morris_weights`` a fourth row holds each pair's geometric weight in the Morris
    Laplacian, f r^2 / (r^2 + MORRIS_EPS h^2) [1/m^3] (the implicit viscosity's matrix
    assembly then gathers no positions, ``sph.viscous.laplacian_assemble``).

    ``exact``: the lists hold only pairs within h already (a search at radius h, which
    applies the same test r^2 < h^2); they are returned as they are and the filtering
    pass (a distance per pair) is skipped.

    ``self_pair``: whether each row holds the particle itself (as a search with
    ``exclude_self=False`` gives); when not, its density term m W(0) is added here. The
    self pair has a zero gradient factor, so the operators that take the factors need it
    not; the step's lists leave it out (one pair in about 30 less in every sweep).
    """
    n = x.shape[0]
    rho = np.empty(n)
    gsum = np.empty((n, 4))
    if exact:
        out_start, out_idx = start, idx
    else:
        kept = np.empty(idx.shape[0], dtype=np.bool_)
        out_start = _support_counts(x, start, idx, float(h), period, kept)
        out_idx = np.empty(out_start[n], dtype=np.int32)
        _support_filter(start, idx, kept, out_start, out_idx)
        del kept
    f = np.empty(out_idx.shape[0], dtype=np.float32)
    g = np.empty((4 if morris_weights else 3, out_idx.shape[0] if out_idx.shape[0] <= gradient_pairs else 0),
                 dtype=np.float32)
    rho_self = 0.0 if self_pair else float(m) * kernel_value(W, 0.0, float(h))
    _support_sums(x, out_start, out_idx, float(m), float(h), W, dW, period, rho_self, f, g, rho, gsum)
    return out_start, out_idx, f, rho, gsum, g


@njit(**PARALLEL)
def density_alpha_walls(x, xb, fb_start, fb_idx, psi_b, h, W, dW, period, m, gsum, rho, alpha):
    """Add the wall terms to the fluid part of the density from ``within_support`` and compute
    alpha_i: together the same as ``density_alpha`` (``rho`` is completed in place)."""
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    c = kernel_coefficients(W, dW, h)  # once per pass: no branch on the kernel per pair
    for i in prange(x.shape[0]):
        r_i = rho[i]
        gx = gsum[i, 0]
        gy = gsum[i, 1]
        gz = gsum[i, 2]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
            b = np.uint64(fb_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
            w, f = _pair_terms(c, math.sqrt(dx * dx + dy * dy + dz * dz), h)
            r_i += psi_b[b] * w
            f *= psi_b[b]
            gx += f * dx
            gy += f * dy
            gz += f * dz
        rho[i] = r_i
        den = gx * gx + gy * gy + gz * gz + gsum[i, 3]
        alpha[i] = r_i / den if den > 1e-9 * (m / (h * h * h * h)) ** 2 else 0.0


def grad_factors(xq, start, idx, xs, h, dW, period):
    """Kernel-gradient factors dW(r_ij)/r_ij [1/m^5], float32, of the pairs of the CSR lists
    ``(start, idx)``: neighbours among the points ``xs`` of each query point of ``xq``.

    gradW_ij = factor_s * x_ij for the pair in slot s. Computed once per step, they let the
    iterative solvers (pressure, viscosity CG) evaluate no kernel and take no square root;
    float32 halves their memory traffic (4 bytes a pair). The pair (i, j) and its mirror
    (j, i) get bit-identical factors (r is the same), so operators built on them keep their
    exact transposes.
    """
    f = np.empty(idx.shape[0], dtype=np.float32)
    _pair_factors(xq, start, idx, xs, float(h), dW, period, f)
    return f


@njit(**DEVICE)
def _pair_terms(c, r, h):
    """(W(r), dW(r)/r) for kernel coefficients ``c`` (``kernels.kernel_coefficients``) from
    one evaluation; the factor (gradW_ij = factor * x_ij) is 0 at r = 0 (self pair)."""
    w, d = kernel_pair(c, r)
    return w, (d / r if r >= 1e-12 * h else 0.0)


@njit(**DEVICE)
def _grad_factor(c, r, h):
    """dW(r)/r alone (``_pair_terms``; the unused W is compiled away)."""
    return _pair_terms(c, r, h)[1]


def density_alpha(x, xb, ff_start, ff_idx, fb_start, fb_idx, m, psi_b, h, W, dW, period, rho, alpha):
    r"""Summation density (paper Eq. 6, Akinci boundary) and the factor alpha_i (Eq. 21).

    .. math::

        \rho_i = \sum_j m W_{ij} + \sum_b \psi_b W_{ib}, \qquad
        \alpha_i = \frac{\rho_i}{|\sum_j m \nabla W_{ij} + \sum_b \psi_b \nabla W_{ib}|^2
                    + \sum_j |m \nabla W_{ij}|^2}

    The denominator is the diagonal of the pressure system D D^T (see
    ``rheosph.sph.wall_pressure``) for a fluid row. ``rho`` [kg/m^3] and ``alpha``
    [m^5/kg] are written in place; alpha is 0 for a particle with no neighbours.

    The step computes the same in two parts, ``within_support`` (the fluid pairs, together
    with the pair factors) and ``density_alpha_walls``; this is their composition for given
    fluid-fluid lists.
    """
    rho_ff, gsum = within_support(x, ff_start, ff_idx, m, h, W, dW, period)[3:5]
    rho[:] = rho_ff
    density_alpha_walls(x, xb, fb_start, fb_idx, psi_b, h, W, dW, period, m, gsum, rho, alpha)


@njit(**DEVICE)
def strain_of_gradient(gxx, gxy, gxz, gyx, gyy, gyz, gzx, gzy, gzz):
    """The strain-rate tensor gamma = grad v + grad v^T [1/s] of a velocity gradient given
    row by row (g_ab = d v_a / d x_b), as its six independent entries (xx, yy, zz, xy, xz, yz)."""
    return 2.0 * gxx, 2.0 * gyy, 2.0 * gzz, gxy + gyx, gxz + gzx, gyz + gzy


@njit(**DEVICE)
def strain_norm(g0, g1, g2, g3, g4, g5):
    """The shear rate sqrt(gamma : gamma) [1/s] of the six entries ``strain_of_gradient`` gives."""
    return math.sqrt(g0 * g0 + g1 * g1 + g2 * g2 + 2.0 * (g3 * g3 + g4 * g4 + g5 * g5))


@njit(**PARALLEL)
def strain_rate(x, v, rho, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, vol_b, wall, period, out):
    """Strain-rate tensor gamma = grad v + grad v^T as a 6-vector (xx, yy, zz, xy, xz, yz) [1/s],
    or, when ``out`` has one column, only its Frobenius norm sqrt(gamma : gamma), the shear rate.

    .. math::

        (\\nabla v)_i = \\sum_j \\frac{m}{\\rho_j} (v_j - v_i) \\otimes \\nabla W_{ij}
                      + w \\sum_b V_b (v_b - v_i) \\otimes \\nabla W_{ib}

    with static walls (v_b = 0) and wall factor w (1 = no-slip, 0 = no wall
    friction); ``ff_f``, ``fb_f`` are the pair factors dW/r (``grad_factors``). Paper deviation: Eq. 9 writes v_ji = v_i - v_j; with
    gradW_ij = grad_i W(x_i - x_j) the consistent sign is v_j - v_i (exact for
    linear fields on a full neighbourhood).
    """
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    n = x.shape[0]
    for i in prange(n):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]  # held in registers: the stores to out may alias v for all Numba knows
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        gxx = 0.0
        gxy = 0.0
        gxz = 0.0
        gyx = 0.0
        gyy = 0.0
        gyz = 0.0
        gzx = 0.0
        gzy = 0.0
        gzz = 0.0
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
            f = m / rho[j] * ff_f[s]
            ux = f * (v[j, 0] - vi0)
            uy = f * (v[j, 1] - vi1)
            uz = f * (v[j, 2] - vi2)
            gxx += ux * dx
            gxy += ux * dy
            gxz += ux * dz
            gyx += uy * dx
            gyy += uy * dy
            gyz += uy * dz
            gzx += uz * dx
            gzy += uz * dy
            gzz += uz * dz
        if wall != 0.0:
            for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
                b = np.uint64(fb_idx[s])
                dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
                f = -wall * vol_b[b] * fb_f[s]
                ux = f * vi0
                uy = f * vi1
                uz = f * vi2
                gxx += ux * dx
                gxy += ux * dy
                gxz += ux * dz
                gyx += uy * dx
                gyy += uy * dy
                gyz += uy * dz
                gzx += uz * dx
                gzy += uz * dy
                gzz += uz * dz
        g0, g1, g2, g3, g4, g5 = strain_of_gradient(gxx, gxy, gxz, gyx, gyy, gyz, gzx, gzy, gzz)
        if out.shape[1] == 1:  # the shear rate only: the Frobenius norm of gamma
            out[i, 0] = strain_norm(g0, g1, g2, g3, g4, g5)
        else:
            out[i, 0] = g0
            out[i, 1] = g1
            out[i, 2] = g2
            out[i, 3] = g3
            out[i, 4] = g4
            out[i, 5] = g5


#: Regulariser of the Morris pair Laplacian, r^2 + MORRIS_EPS h^2 (h the support radius): the
#: usual 0.01 times the squared smoothing length h/2. With 0.01 h^2 (four times more) the
#: lattice's nearest pairs (r = h/2) were weighted 4 % low and a Newtonian channel ran about
#: 0.8 % too fast at every resolution (measured, docs/method.md).
MORRIS_EPS = 0.0025


def lattice_offsets(spacing, h):
    """Distances [m] and squared z offsets [m^2] of the cubic-lattice offsets k spacing within
    the support, |k spacing| < h, the origin included (its distance 0)."""
    k = int(math.ceil(h / spacing))
    r1 = np.arange(-k, k + 1) * spacing
    gx, gy, gz = np.meshgrid(r1, r1, r1, indexing="ij")
    r = np.sqrt(gx**2 + gy**2 + gz**2).ravel()
    inside = r < h
    return r[inside], (gz**2).ravel()[inside]


def lattice_mass(rho0, spacing, h, W):
    """Particle mass [kg] that gives exactly ``rho0`` [kg/m^3] at an interior particle of a
    cubic lattice of ``spacing`` [m] with support ``h`` [m]:

        m = rho0 / sum_k W(|k| spacing, h)

    over the lattice offsets k (``lattice_offsets``). The kernel sum of a lattice is not
    exactly 1 / spacing^3 (at h = 2 spacing m is 0.003 % above rho0 spacing^3 with the cubic
    spline, 3.3 % below with the Wendland C2 kernel), so a block initialised on the lattice
    starts at rest density with this m and not with rho0 spacing^3. ``W``: the
    kernel's W(r, h) [1/m^3] (``rheosph.kernels.get_kernel(name)[0]``), not its id:
    ``kernel_value`` called from Python differs from it in the last digit at some h (h = 3
    spacing), which would change the mass."""
    dist, _ = lattice_offsets(spacing, h)
    s = sum(W(float(q), float(h)) for q in dist)
    return float(rho0) / s


def lattice_gradient_scale(spacing, h, W, dW):
    """Factor [1] by which the symmetric pressure force overestimates the gradient of a
    linear pressure at an interior particle of a cubic lattice of ``spacing`` [m] with
    support ``h`` [m]. For p = c z at uniform density, -sum_k m (p_i + p_k) / rho0^2 gradW_ik
    is -(c / rho0) M along z, with the lattice's first moment

        M = -V sum_k (dW(|k|) / |k|) k_z^2,   V = 1 / sum_k W(|k|)

    over the lattice offsets k (``lattice_offsets``; V the lattice volume of a particle, as
    in ``lattice_mass``). M is 1.0201 for the cubic spline at h = 2 spacing, 0.950 for the
    Wendland C2 kernel: the pressure that balances gravity in the projection is off by that
    factor from rho0 g (H - z), and ``pressure.PressureProjection`` reports the fluid's
    pressure times M.
    ``W``, ``dW``: the kernel's W(r, h) and dW/dr(r, h) (``rheosph.kernels.get_kernel``)."""
    r, z2 = lattice_offsets(spacing, h)
    volume = lattice_mass(1.0, spacing, h, W)  # m / rho0
    moment = 0.0
    for q, zz in zip(r[r > 0.0], z2[r > 0.0]):
        moment -= volume * float(zz) * dW(float(q), float(h)) / float(q)
    return float(moment)


def morris_lattice_scale(spacing, h, kid):
    """Factor [1] that makes the Morris pair Laplacian exact for a quadratic field in the
    interior of a cubic lattice of ``spacing`` [m] with support ``h`` [m], kernel id ``kid``.

    The pair sum approximates the Laplacian only up to a factor set by h / spacing, the
    kernel and the regulariser (the lattice sum is not the integral): at h = 2 spacing with
    the cubic spline it is 1.3 % too strong with MORRIS_EPS = 0.0025 and 0.8 % too weak with
    0.01, at every resolution, so channel flows did not converge below that (measured). As
    ``lattice_mass`` does for the density, the factor is computed once from the lattice:
    1 / L(z^2 / 2) with V = 1 / sum W, the lattice volume of a particle.
    """
    r, z2 = lattice_offsets(spacing, h)
    volume = 1.0 / sum(kernel_value(kid, float(q), float(h)) for q in r)
    lap = 0.0
    for q, zz in zip(r[r > 0.0], z2[r > 0.0]):
        f = kernel_derivative(kid, float(q), float(h)) / q
        lap -= volume * zz * f * q * q / (q * q + MORRIS_EPS * h * h)
    return 1.0 / lap


@njit(**DEVICE)
def morris_pair_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, x, scale, mu, rho, j, m, ff_f, s, per, eps2):
    """Weight w_ij < 0 [1/s] of fluid neighbour j in the Morris pair Laplacian of particle i
    (at ``xi0, xi1, xi2`` [m], with its scale s_i [1], mu_i [Pa s] and rho_i [kg/m^3]),
    a_i += w_ij (v_i - v_j):

        w_ij = (s_i + s_j) / 2 m (mu_i + mu_j) / (rho_i rho_j) f r^2 / (r^2 + eps2),

    r = |x_i - x_j| (minimum image on the periodic axes ``per``), f = ``ff_f[s]`` = dW/r
    [1/m^5] of the pair in slot s, ``eps2`` = MORRIS_EPS h^2 [m^2]. The one definition that
    the operator (``laplacian_viscous_accel``) and its Jacobi diagonal
    (``sph.viscous.laplacian_assemble``) share, so that the diagonal is exactly the
    operator's.

    The loads follow the pair offset in the order below on purpose: with the ``reassoc``
    flag LLVM orders the factors of a product by where their loads stand, so moving a load
    changes the rounding (measured: the scenes of a 20-step run then differed in the last
    digits)."""
    dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
    r2 = dx * dx + dy * dy + dz * dz
    s_j = scale[j]
    mu_j = mu[j]
    rho_j = rho[j]
    f = ff_f[s]
    return morris_pair_factor(s_i, s_j, mu_i, mu_j, rho_i, rho_j, m) * f * r2 / (r2 + eps2)


@njit(**DEVICE)
def morris_pair_factor(s_i, s_j, mu_i, mu_j, rho_i, rho_j, m):
    """(s_i + s_j) / 2 m (mu_i + mu_j) / (rho_i rho_j) [Pa s m^3 / kg]: the part of the Morris
    pair weight (``morris_pair_weight``) that is not the pair's geometry, the same for ij
    and ji; ``sph.viscous.laplacian_assemble`` multiplies it by the stored geometric weight."""
    return 0.5 * (s_i + s_j) * m * (mu_i + mu_j) / (rho_i * rho_j)


@njit(**DEVICE)
def morris_wall_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, xb, psi_b, b, wall, fb_f, s, per, eps2):
    """``(w_ib, dx, dy, dz)``: the weight w_ib < 0 [1/s] of wall particle b in the Morris
    Laplacian of fluid particle i (arguments as for ``morris_pair_weight``; ``wall`` the
    wall friction factor [1]),

        w_ib = s_i wall 2 psi_b mu_i / rho_i^2 f r^2 / (r^2 + eps2),

    and x_i - x_b [m] (minimum image), from which the wall term takes beta_ib
    (``wall_beta``): a_i += w_ib (v_i - v_b) with v_i - v_b from ``wall_relative_velocity``.
    Shared by the operator and its Jacobi diagonal, as ``morris_pair_weight`` is (and with
    its loads in the same place, after the offset)."""
    dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
    r2 = dx * dx + dy * dy + dz * dz
    psi = psi_b[b]
    f = fb_f[s]
    return s_i * wall * 2.0 * psi * mu_i / (rho_i * rho_i) * f * r2 / (r2 + eps2), dx, dy, dz


@njit(**PARALLEL)
def laplacian_viscous_accel(x, v, rho, mu, xb, vb, wb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, psi_b, wall,
                            h, period, out, scale, face):
    """Viscous acceleration of Morris, Fox & Zhu 1997 [m/s^2] for dynamic viscosity mu [Pa s]:

    .. math::

        a_i = \\sum_j \\frac{m (\\mu_i + \\mu_j)}{\\rho_i \\rho_j}
              \\frac{x_{ij} \\cdot \\nabla W_{ij}}{r_{ij}^2 + \\epsilon h^2} v_{ij}
              + w \\sum_b \\frac{2 \\psi_b \\mu_i}{\\rho_i^2}
              \\frac{x_{ib} \\cdot \\nabla W_{ib}}{r_{ib}^2 + \\epsilon h^2} (v_i - v_b)

    with the wall particles' velocity ``vb`` (Nb, 3) [m/s] (zeros for static walls) and the
    angular velocity ``wb`` (Nb, 3) [rad/s] of their wall's rigid motion, which gives the
    velocity v_w of the wall's surface at the no-slip point (``wall_surface_velocity``)

    The pair form of mu Laplacian(v): it acts on every pair's velocity difference, so it
    damps particle-scale noise that the strain-rate form (two first derivatives) cannot
    see. Walls are static and no-slip for w = 1, with the no-slip point on the wall face,
    halfway between the first fluid and the first wall layer: the part of v_i tangential to
    the wall (normal n from sum_b psi_b gradW_ib) is mirrored, v_b,t = -v_i,t (Morris et al.
    extrapolate v_b = -(d_b / d_i) v_i; on the lattice the nearest pairs have d_b = d_i), the
    normal part is left to the pressure. With v_b = 0 the no-slip point sat at the first wall layer
    and a Poiseuille channel of 10 layers ran 22 % too fast; mirroring all of v_i fixed that
    but raised the floor pressure of a tank at rest by 7 % (both measured). Pairwise antisymmetric: fluid-fluid terms
    conserve linear momentum. ``ff_f``, ``fb_f``: pair factors dW/r (``grad_factors``), so that
    x_ij . gradW_ij = factor r_ij^2. ``scale`` (N,): per-particle normalisation, the pair
    taking (s_i + s_j) / 2 (``sph.viscous.laplacian_local_scale``, or ``morris_lattice_scale``
    everywhere; ones: the bare pair sum). ``face`` [m] > 0 (half the particle spacing): the
    tangential part is extrapolated by distance instead of mirrored, v_i - v_b = beta_ib
    (v_i - v_w)_t with beta_ib = 1 + d_b / d_i (``wall_beta``, ``wall_face_distance``); it is 2,
    the mirror, for a lattice row at a flat lattice wall. At a curved wall the fluid lattice
    meets the wall at every distance, and the mirror put the no-slip point off the face
    (docs/method.md, circular Couette). ``face`` <= 0: the mirror.
    """
    per = periodic_lengths(period)  # None or a tuple: see pair_offset
    n = x.shape[0]
    eps2 = MORRIS_EPS * h * h
    for i in prange(n):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        vi0 = v[i, 0]
        vi1 = v[i, 1]
        vi2 = v[i, 2]
        mu_i = mu[i]
        rho_i = rho[i]
        s_i = scale[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            f = morris_pair_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, x, scale, mu, rho, j, m, ff_f, s, per, eps2)
            ax += f * (vi0 - v[j, 0])
            ay += f * (vi1 - v[j, 1])
            az += f * (vi2 - v[j, 2])
        if wall != 0.0 and fb_start[i + 1] > fb_start[i]:
            # wall normal at i (unit; its sign does not matter below) and distance from the face
            nx, ny, nz, d_i = wall_frame(xi0, xi1, xi2, xb, fb_start, fb_idx, fb_f, psi_b, i, per, face)
            # v_i - v_b: the tangential part of the velocity relative to the wall extrapolated
            # (no-slip at the face), the normal part not
            for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
                b = np.uint64(fb_idx[s])
                f, dx, dy, dz = morris_wall_weight(xi0, xi1, xi2, s_i, mu_i, rho_i, xb, psi_b, b, wall, fb_f, s, per,
                                                   eps2)
                w0, w1, w2 = wall_relative_velocity(vi0, vi1, vi2, vb, wb, b, dx, dy, dz, nx, ny, nz, d_i)
                ax += f * w0
                ay += f * w1
                az += f * w2
        out[i, 0] = ax
        out[i, 1] = ay
        out[i, 2] = az
