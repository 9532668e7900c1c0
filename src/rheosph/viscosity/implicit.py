"""Implicit viscosity solver (paper Sec. 5, Algorithm 2): v(t+dt) = v** + dt/rho div(sigma(v(t+dt))).

The viscosity of each particle comes from its shear rate, the Frobenius norm of the SPH
strain-rate tensor (Eq. 9 and 22, ``sph.strain_rate``), through the rheology model
(Eq. 3 for Carreau-Yasuda). The viscous acceleration is the pair form

    a_i = sum_j m (mu_i + mu_j) / (rho_i rho_j) (x_ij . gradW_ij) / (r_ij^2 + eps h^2), eps = MORRIS_EPS v_ij

(Morris et al. 1997, with a no-slip wall term). For the new velocity u the system

    A u = u - dt a_mu(u) = v**

is symmetric positive definite (the pair weights are symmetric in i and j, and m a is a
weighted graph Laplacian), so it is solved by matrix-free conjugate gradients with the
exact Jacobi preconditioner, in Numba kernels. The viscosity is frozen at the strain rate
of the current iterate (Picard); ``nonlinear_iterations`` > 1 re-evaluates mu(gamma_dot)
with the new velocity and solves again.

Paper deviations. (1) Divergence: the strain-rate form of Eq. 10 written as the adjoint of
the gradient (``sph.viscous_accel``; A = M + dt G^T mu G, also symmetric) was tried first:
two first-derivative operators cannot see a velocity that alternates between particle
layers, and in a Poiseuille channel the solve returned a zig-zag profile four times too
fast with the wall layer slipping (measured). The pair form sees every pair's velocity
difference. For flows where mu is constant along the flow direction (channel flows) the
two agree; in general the pair form drops the term div(mu grad v^T), which vanishes for
constant mu in incompressible flow. (2) Linearisation (Eq. 24-26): the paper differentiates
mu(gamma) gamma as if mu were a pure power law, n K (mu0 - mu_inf) gamma^(n-1); rheosph
keeps the exact model and freezes mu per Picard update, which keeps A symmetric positive
definite.

The initial guess is v** (the velocity after the pressure projection): the particle
order changes with the Z-order sort, and v** is within one step's viscous change of the
solution.
"""

import math

import numpy as np
from numba import njit, prange

from .._numba import PARALLEL
from ..sph import MORRIS_EPS, laplacian_viscous_accel, pair_offset, strain_rate
from ..sph.viscous import corrected_shear_rate


@njit(**PARALLEL)
def _jacobi_diagonal(x, rho, mu, xb, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, vol_b, wall, h, period, dt,
                     out, scale):
    """Preconditioner: 1 + dt times the diagonal of the pair (Morris) Laplacian with the same
    mu, which has the scale of the diagonal of dt G^T mu G / m."""
    per = (period[0], period[1], period[2])  # a tuple: no reference counting per pair
    eps2 = MORRIS_EPS * h * h
    for i in prange(x.shape[0]):
        acc = 0.0
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        xi2 = x[i, 2]
        mu_i = mu[i]
        rho_i = rho[i]
        for s in range(np.uint64(ff_start[i]), np.uint64(ff_start[i + 1])):
            j = np.uint64(ff_idx[s])
            if j == np.uint64(i):
                continue
            dx, dy, dz = pair_offset(xi0, xi1, xi2, x, j, per)
            r2 = dx * dx + dy * dy + dz * dz
            acc -= m * (mu_i + mu[j]) / (rho_i * rho[j]) * ff_f[s] * r2 / (r2 + eps2)
        for s in range(np.uint64(fb_start[i]), np.uint64(fb_start[i + 1])):
            b = np.uint64(fb_idx[s])
            dx, dy, dz = pair_offset(xi0, xi1, xi2, xb, b, per)
            r2 = dx * dx + dy * dy + dz * dz
            acc -= wall * 4.0 * vol_b[b] * mu_i / rho_i * fb_f[s] * r2 / (r2 + eps2)
        out[i] = 1.0 + dt * scale * acc


@njit(**PARALLEL)
def _cg_residual(b, u, acc, dt, r):
    """r = b - A u with A u = u - dt acc. Returns r . r."""
    rr = 0.0
    for i in prange(u.shape[0]):
        for c in range(3):
            ri = b[i, c] - (u[i, c] - dt * acc[i, c])
            r[i, c] = ri
            rr += ri * ri
    return rr


@njit(**PARALLEL)
def _cg_precondition(r, diag, p):
    """p = r / diag. Returns r . p."""
    rz = 0.0
    for i in prange(r.shape[0]):
        inv = 1.0 / diag[i]
        for c in range(3):
            p[i, c] = r[i, c] * inv
            rz += r[i, c] * r[i, c] * inv
    return rz


@njit(**PARALLEL)
def _cg_curvature(p, acc, dt):
    """p . A p with A p = p - dt acc."""
    total = 0.0
    for i in prange(p.shape[0]):
        for c in range(3):
            total += p[i, c] * (p[i, c] - dt * acc[i, c])
    return total


@njit(**PARALLEL)
def _cg_advance(u, r, p, acc, dt, diag, step):
    """u += step p, r -= step A p. Returns (r . z, r . r) with z = r / diag."""
    rz = 0.0
    rr = 0.0
    for i in prange(u.shape[0]):
        inv = 1.0 / diag[i]
        for c in range(3):
            u[i, c] += step * p[i, c]
            ri = r[i, c] - step * (p[i, c] - dt * acc[i, c])
            r[i, c] = ri
            rz += ri * ri * inv
            rr += ri * ri
    return rz, rr


@njit(**PARALLEL)
def _cg_direction(p, r, diag, beta):
    """p = r / diag + beta p."""
    for i in prange(p.shape[0]):
        inv = 1.0 / diag[i]
        for c in range(3):
            p[i, c] = r[i, c] * inv + beta * p[i, c]


class ImplicitViscosity:
    """Implicit viscous step with mu(gamma_dot) from a rheology model.

    Parameters
    ----------
    model : rheosph.rheology model
        Viscosity as a function of the shear rate, in the unit of the material.
    dynamic_factor : float
        rho0 when the model gives kinematic viscosity [m^2/s], 1 when dynamic [Pa s].
    tolerance : float
        Relative residual |A u - v**| / |v**| at which CG stops.
    max_iterations : int
        CG iterations per solve.
    nonlinear_iterations : int
        Picard updates of mu per step.
    wall : float
        Wall friction factor (1 = no-slip).
    """

    def __init__(self, model, dynamic_factor=1.0, tolerance=1e-6, max_iterations=300, nonlinear_iterations=1,
                 wall=1.0, scale=1.0, shear_rate="corrected"):
        self.scale = float(scale)  # morris_lattice_scale
        self.shear_rate = shear_rate
        self._vb = np.zeros((0, 3))  # the wall particles' velocity [m/s]
        self.model = model
        self.dynamic_factor = float(dynamic_factor)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.nonlinear_iterations = int(nonlinear_iterations)
        self.wall = float(wall)
        self._n = -1

    def _scratch(self, n):
        if n != self._n:
            self._gamma = np.zeros((n, 1))  # the shear rate is wanted, not the tensor
            self._acc = np.zeros((n, 3))
            self._diag = np.zeros(n)
            self._b = np.zeros((n, 3))
            self._r = np.zeros((n, 3))
            self._p = np.zeros((n, 3))
            self._n = n

    def _strain(self, d, u, rho):
        if self.shear_rate == "corrected":
            if self._vb.shape[0] != d.xb.shape[0]:
                self._vb = np.zeros((d.xb.shape[0], 3))  # static walls
            corrected_shear_rate(d.x, u, rho, d.xb, self._vb, *d.fluid_factor_lists, d.m, d.psi_b, d.vol_b, self.wall,
                                 d.period, True, self._gamma[:, 0])
            return
        strain_rate(d.x, u, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, self.wall, d.period, self._gamma)

    def _viscous_accel(self, d, u, rho, mu):
        """a_mu(u) into ``self._acc``: the pair form of the viscous acceleration; A u = u - dt a_mu(u)."""
        laplacian_viscous_accel(d.x, u, rho, mu, d.xb, *d.fluid_factor_lists, d.m, d.psi_b, self.wall, d.h,
                                d.period, self._acc, self.scale)
        return self._acc

    def update_viscosity(self, d, u, rho, mu, gamma_dot):
        """mu = factor * model(gamma_dot(u)) [Pa s] and gamma_dot [1/s], in place."""
        self._scratch(d.n)
        self._strain(d, u, rho)
        gamma_dot[:] = self._gamma[:, 0]
        mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)

    def apply(self, d, v, rho, mu, gamma_dot, dt, shear_rate=True):
        """Replace ``v`` (v**, N x 3) [m/s] by v(t + dt) in place; write ``mu`` [Pa s] and
        ``gamma_dot`` [1/s] of the last Picard update (from v** with one update; the solve
        needs it, so ``shear_rate`` is ignored). Returns (CG iterations summed over the Picard updates, final
        relative residual)."""
        n = d.n
        self._scratch(n)
        b, r, p = self._b, self._r, self._p
        b[:] = v
        u = v
        total = 0
        rel = 0.0
        bnorm = math.sqrt(float(np.einsum("ij,ij->", b, b)))
        for k in range(self.nonlinear_iterations):
            if k == 0 and self.shear_rate == "corrected":
                # mu from the shear rate of the last step's solved velocity (written below):
                # v** carries this step's explicit body-force kick, which the wall's
                # mirrored velocity turns into a spurious wall shear (measured: the wall
                # layer's shear rate of a power-law channel came out 1.6 times too high)
                mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)
            else:
                self.update_viscosity(d, u, rho, mu, gamma_dot)
            if bnorm == 0.0 or not np.any(mu):
                break
            rr = _cg_residual(b, u, self._viscous_accel(d, u, rho, mu), dt, r)
            it = 0
            rel = math.sqrt(rr) / bnorm
            if rel > self.tolerance:  # the preconditioner only when there is something to solve
                _jacobi_diagonal(d.x, rho, mu, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, self.wall, d.h, d.period,
                                 dt, self._diag, self.scale)
                rz = _cg_precondition(r, self._diag, p)
            while rel > self.tolerance and it < self.max_iterations:
                pAp = _cg_curvature(p, self._viscous_accel(d, p, rho, mu), dt)
                if pAp <= 0.0:
                    break
                rz_new, rr = _cg_advance(u, r, p, self._acc, dt, self._diag, rz / pAp)
                _cg_direction(p, r, self._diag, rz_new / rz)
                rz = rz_new
                it += 1
                rel = math.sqrt(rr) / bnorm
            total += it
        if self.shear_rate == "corrected":
            # the shear rate of the solved velocity: the output's, and the next step's mu
            self._strain(d, u, rho)
            gamma_dot[:] = self._gamma[:, 0]
        return total, rel
