"""Pressure projection with a separate stiffness k_i per particle (paper Sec. 4, Algorithm 1).

Y. Zhang, X. Ban, X. Wang, X. Liu, "A Symmetry Particle Method towards Implicit
Non-Newtonian Fluids", Symmetry 9(2):26, 2017, doi:10.3390/sym9020026.

The iteration is that of DFSPH's constant-density solver (Bender & Koschier 2015,
doi:10.1145/2786784.2786796): the paper's alpha_i (Eq. 21) is DFSPH's factor,
and its k_i is DFSPH's kappa_i = p_i / rho_i [m^2/s^2]. Each iteration

1. predicts the density from the current velocities (Eq. 19),
   rho*_i = rho_i + dt sum_j m (v_i - v_j) . gradW_ij (+ boundary),
2. sets the stiffness increment k_i = (rho*_i - rho0) alpha_i / dt^2 (Eq. 21),
3. applies the symmetric velocity update of Algorithm 1,
   v_i -= dt sum_j m (k_i / rho_i + k_j / rho_j) gradW_ij,

until the average compression mean(max(rho* - rho0, 0)) / rho0 is below eta
(and at least ``min_iterations`` updates were made).

Paper deviation (signs): Eq. 20-21 write k_i = (rho0 - rho*_i) alpha_i / dt^2 together
with the update v** = v* - dt sum(...). With gradW_ij pointing from i towards j
(dW/dr < 0) a compressed particle (rho* > rho0) must be pushed along -gradW_ij,
so the stiffness is (rho*_i - rho0) alpha_i / dt^2 >= 0.

Choices the paper leaves open:

* Free surface: only compression is corrected (increments >= 0, as in DFSPH), so the
  fluid never pulls itself together by negative pressure.
* Warm start: ``warm_start_factor`` (0.5) times the previous step's pressure
  p_i = rho_i * sum k_i is applied first. With increments >= 0 a full warm start could
  never lower the pressure again; the factor lets an excess decay.
* Divergence solve (paper addition, DFSPH): before the external forces, the same
  iteration removes the compressive velocity divergence (``solve_divergence``).
* Walls mirror the pressure of the fluid particle (see ``sph.pressure_accel``).

Known limitation (open, issue 2): in a hydrostatic tank the fluid does not come to
rest: starting from a lattice at rest the velocities grow to O(1) m/s within a few
hundred steps at the default tolerance (``tests/test_hydrostatic.py`` records this as
an expected failure). A single tightly converged projection does give the hydrostatic
pressure profile (within 2 % of rho g (H - z) in the column), so the operators are
consistent; the step-to-step dynamics of the partially converged, one-sided iteration
are not yet stable.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from .._numba import PARALLEL
from ..sph import density_change, pressure_accel


@dataclass(frozen=True)
class ProjectionResult:
    """Outcome of one projection."""

    iterations: int  #: velocity updates made
    density_error_avg: float  #: mean relative compression of the final prediction
    density_error_max: float  #: max relative compression of the final prediction
    converged: bool


@njit(**PARALLEL)
def _stiffness_increment(rho, drho, alpha, dt, rho0, err, dkappa):
    """Compression err_i = max(rho*_i - rho0, 0) / rho0 of the predicted density
    rho*_i = rho_i + dt drho_i, and the stiffness that removes it,
    dkappa_i = max(rho*_i - rho0, 0) alpha_i / dt^2 (Eq. 21, sign corrected).

    Only compression is corrected (as in DFSPH): increments are >= 0. Allowing
    negative increments makes the unrelaxed Jacobi iteration diverge near walls
    (measured), and relaxing it (omega = 0.5) converges far more slowly."""
    inv_dt2 = 1.0 / (dt * dt)
    for i in prange(rho.shape[0]):
        e = rho[i] + dt * drho[i] - rho0
        if e > 0.0:
            err[i] = e / rho0
            dkappa[i] = e * alpha[i] * inv_dt2
        else:
            err[i] = 0.0
            dkappa[i] = 0.0


class PressureProjection:
    """Per-particle-stiffness pressure projection; owns its scratch arrays.

    Parameters
    ----------
    eta : float
        Tolerance on the average relative density error (paper: 0.01).
    min_iterations, max_iterations : int
        Bounds on the number of velocity updates per step (paper: at least 2).
    warm_start : bool
        Start from the previous step's pressure.
    """

    def __init__(self, eta=1e-3, min_iterations=2, max_iterations=100, warm_start=True, warm_start_factor=0.5, divergence=True):
        self.eta = float(eta)
        self.min_iterations = int(min_iterations)
        self.max_iterations = int(max_iterations)
        self.warm_start = bool(warm_start)
        self.warm_start_factor = float(warm_start_factor)
        self.divergence = bool(divergence)
        self._n = -1

    def _scratch(self, n):
        if n != self._n:
            self._kappa = np.zeros(n)
            self._dkappa = np.zeros(n)
            self._drho = np.zeros(n)
            self._err = np.zeros(n)
            self._acc = np.zeros((n, 3))
            self._rho_ref = np.zeros(n)
            self._n = n

    def solve(self, d, rho, alpha, v, p, dt, rho0) -> ProjectionResult:
        """Correct the velocities ``v`` (N,3) [m/s] in place so the predicted density
        stays within ``eta`` of ``rho0`` [kg/m^3]; write the pressure ``p`` [Pa] in place.

        Parameters
        ----------
        d : rheosph.sph.Discretisation
        rho, alpha : (N,) summation density [kg/m^3] and factor alpha_i [m^5/kg]
        v : (N,3) predicted velocities v* (in), v** (out) [m/s]
        p : (N,) previous pressure (warm start, in), new pressure (out) [Pa]
        dt : float, time step [s]
        rho0 : float, rest density [kg/m^3]
        """
        self._scratch(d.n)
        kappa = self._kappa
        if self.warm_start:
            np.divide(p, rho, out=kappa)
            kappa *= self.warm_start_factor
            pressure_accel(d.x, rho, kappa, *self._args(d), self._acc)
            v += dt * self._acc
        else:
            kappa[:] = 0.0
        res = self._iterate(d, rho, rho, alpha, v, dt, rho0, kappa, self.eta)
        np.multiply(rho, kappa, out=p)
        return res

    def solve_divergence(self, d, rho, alpha, v, dt, rho0) -> ProjectionResult:
        """Remove the compressive velocity divergence of ``v`` in place (DFSPH's divergence-free
        solver, Bender & Koschier 2015): the same iteration with the static density error left
        out, i.e. the predicted density rho0 + dt drho_i must not exceed rho0. Paper addition:
        without it the velocity that the density solve leaves behind after removing a
        compression makes the fluid bounce off walls, and the bounces grow."""
        self._scratch(d.n)
        self._rho_ref.fill(rho0)
        self._kappa[:] = 0.0
        return self._iterate(d, rho, self._rho_ref, alpha, v, dt, rho0, self._kappa, self.eta)

    @staticmethod
    def _args(d):
        return (d.xb, d.ff_start, d.ff_idx, d.fb_start, d.fb_idx, d.m, d.psi_b, d.h, d.dW, d.period)

    def _iterate(self, d, rho, rho_ref, alpha, v, dt, rho0, kappa, eta):
        n = d.n
        dkappa, drho, err, acc = self._dkappa, self._drho, self._err, self._acc
        args = self._args(d)
        it = 0
        while True:
            density_change(d.x, v, *args, drho)
            _stiffness_increment(rho_ref, drho, alpha, dt, rho0, err, dkappa)
            avg = float(np.sum(err)) / max(n, 1)
            converged = avg <= eta
            if (converged and it >= self.min_iterations) or it >= self.max_iterations:
                break
            kappa += dkappa
            pressure_accel(d.x, rho, dkappa, *args, acc)
            v += dt * acc
            it += 1
        return ProjectionResult(it, avg, float(err.max()) if n else 0.0, converged)
