"""Pressure projection with a separate stiffness k_i per particle (paper Sec. 4, Algorithm 1).

Y. Zhang, X. Ban, X. Wang, X. Liu, "A Symmetry Particle Method towards Implicit
Non-Newtonian Fluids", Symmetry 9(2):26, 2017, doi:10.3390/sym9020026.

The iteration is that of DFSPH's constant-density solver (Bender & Koschier 2015,
doi:10.1145/2786784.2786796): the paper's alpha_i (Eq. 21) is DFSPH's factor, and its
k_i is DFSPH's kappa_i = p_i / rho_i [m^2/s^2]. Each iteration

1. predicts the density of every particle from the current velocities (Eq. 19),
   rho*_a = rho_a + dt (D v)_a, with (D v)_a = sum_j m_j (v_a - v_j) . gradW_aj,
2. gives each compressed particle the stiffness increment
   k_a = (rho*_a - rho0) alpha_a / dt^2 (Eq. 21),
3. applies the symmetric velocity update of Algorithm 1,
   v_i -= dt sum_j m_j (k_i / rho_i + k_j / rho_j) gradW_ij,

until the average compression mean(max(rho* - rho0, 0)) / rho0 over the fluid is below
eta (and at least ``min_iterations`` updates were made).

Paper deviation (signs): Eq. 20-21 write k_i = (rho0 - rho*_i) alpha_i / dt^2 together
with the update v** = v* - dt sum(...). With gradW_ij pointing from i towards j
(dW/dr < 0) a compressed particle (rho* > rho0) must be pushed along -gradW_ij, so the
stiffness is (rho*_i - rho0) alpha_i / dt^2 >= 0.

Additions (the paper is silent on walls and the free surface):

* Wall particles are particles of the system: they have a predicted density and a
  stiffness of their own (they do not move), and the velocity update is exactly the
  transpose of the density prediction (``rheosph.sph.wall_pressure``). The symmetry
  means the walls never feed kinetic energy into the fluid (a mirrored wall pressure,
  p_b = p_i, did: a tank of fluid at rest gained energy step after step), and the walls'
  own pressure supports a fluid particle whose neighbourhood they complete. A wall
  particle takes part only where fluid covers it (``wall_coverage``).
* Free surface: only compression is corrected (increments >= 0, as in DFSPH). Increments
  of both signs made the unrelaxed iteration diverge near walls (measured).
* Divergence solve (DFSPH): before the external forces, the same iteration without the
  static density error removes the compressive velocity divergence. Without it the
  loose tolerance lets a tank of fluid bounce on its floor.
* Warm start (off by default, density solve only): ``warm_start_factor`` times the
  previous step's stiffness is applied first, when the previous step iterated past the
  minimum (and then for 16 steps before a cold step checks again). With increments >= 0 a
  full warm start could never lower the pressure again; with the factor an excess decays.
  Warm-starting the divergence solve too threw a particle through the wall of the default
  dam break (measured), so it starts cold. It saved little pressure work and raised the
  velocity noise of a settled tank, hence off (docs/method.md, docs/performance.md).
* The divergence solve stops at its own tolerance ``divergence_eta`` (unset: ``eta``).
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from .._numba import SERIAL
from ..sph import add_divergence_of_uniform, divergence_all, pressure_accel_walls, wall_density, wall_diagonal


@dataclass(frozen=True)
class ProjectionResult:
    """Outcome of one projection."""

    iterations: int  #: velocity updates made
    density_error_avg: float  #: mean relative compression of the final prediction (fluid)
    density_error_max: float  #: max relative compression of the final prediction (fluid)
    converged: bool


@njit(**SERIAL)
def _stiffness_increment(rho, drho, inv_diag, dt, rho0, nf, density, err, dpi):
    """err_a = max(rho*_a - rho0, 0) / rho0 with rho*_a = rho_a + dt drho_a (rho_a = rho0 when
    ``density`` is false: the divergence solve), and the
    increment of pi = k / rho = p / rho^2: dpi_a = max(rho*_a - rho0, 0) / (dt^2 diag_a)
    (that is k_a = (rho*_a - rho0) alpha_a / dt^2 with alpha_a = rho_a / diag_a, Eq. 21).
    Returns the sum of err over the first ``nf`` rows (the fluid). Serial, so that the sum
    (which stops the iteration) does not depend on the thread count (``rheosph.threads``)."""
    inv_dt2 = 1.0 / (dt * dt)
    total = 0.0
    for a in range(drho.shape[0]):
        e = (rho[a] - rho0 if density else 0.0) + dt * drho[a]
        if e > 0.0:
            err[a] = e / rho0
            dpi[a] = e * inv_dt2 * inv_diag[a]
        else:
            err[a] = 0.0
            dpi[a] = 0.0
        if a < nf:
            total += err[a]
    return total


class PressureProjection:
    """Algorithm 1 with a per-particle stiffness on the fluid and on the wall particles.

    Parameters
    ----------
    rho_wall_static : (Nb,) float64
        Wall-wall part of the wall particles' density, sum_k psi_k W_bk [kg/m^3].
    eta : float
        Tolerance on the average relative density error (paper: 0.01).
    min_iterations, max_iterations : int
        Bounds on the number of velocity updates per solve (paper: at least 2), for the
        density and the divergence solve alike.
    divergence_min_iterations : int or None
        Least number of updates of the divergence solve (None: ``min_iterations``).
    divergence_eta : float or None
        Tolerance of the divergence solve (None: ``eta``): the same average compression,
        that of one step of the velocity divergence alone.
    pressure_scale : float
        The fluid pressure ``p`` that ``solve`` writes is this factor times the solve's
        multiplier pi rho^2: ``sph.lattice_gradient_scale``, the factor by which the symmetric
        pressure force overestimates the gradient of a linear pressure inside the lattice
        (1.0201 at the defaults). The wall particles' multipliers (``wall_pressure``) are
        reported as they are: their rows are not interior ones (scaled too, the floor pressure
        of a settled tank went from 4 to 6 % above rho0 g H, measured). The solve and the
        velocities do not depend on it.
    warm_start : bool
        Start the density solve from ``warm_start_factor`` times the previous step's
        stiffness (kept per particle, re-sorted with the particles: ``attach``) when the
        previous step needed more than ``min_iterations``; the divergence solve always
        starts cold.
    divergence : bool
        Also remove the compressive velocity divergence before the external forces.
    wall_coverage : float
        A wall particle takes part when the fluid part of its density is at least this
        fraction of rho0 (wall particles in the thick corners of a container have a
        wall-only density close to rho0 and would otherwise demand pressure at the
        waterline and fling the surface particles next to them off the wall).
    """

    def __init__(self, rho_wall_static, eta=1e-3, min_iterations=2, max_iterations=100, warm_start=False,
                 warm_start_factor=0.5, divergence=True, wall_coverage=0.08, divergence_min_iterations=None,
                 divergence_eta=None, pressure_scale=1.0):
        self.rho_wall_static = np.ascontiguousarray(rho_wall_static, dtype=np.float64)
        self.eta = float(eta)
        self.divergence_eta = self.eta if divergence_eta is None else float(divergence_eta)
        self.pressure_scale = float(pressure_scale)
        self.min_iterations = int(min_iterations)
        self.max_iterations = int(max_iterations)
        self.divergence_min_iterations = self.min_iterations if divergence_min_iterations is None \
            else int(divergence_min_iterations)
        self.warm_start = bool(warm_start)
        self.warm_start_factor = float(warm_start_factor)
        self.divergence = bool(divergence)
        self.wall_coverage = float(wall_coverage)
        nb = self.rho_wall_static.shape[0]
        self.pi_wall = np.zeros(nb)  # density solve, per wall particle (full set)
        self._warm = np.zeros(0)  # density solve, per fluid particle (warm start)
        self._n = -1
        self._cap = 0
        self._active = self._kept = np.zeros(0, dtype=np.int64)
        self._divergence_step = False
        self._last_iterations = 0
        self._warm_streak = 0

    @classmethod
    def from_config(cls, cfg, rho_wall_static, pressure_scale=1.0):
        """The projection of a ``[pressure]`` table ``cfg`` (``rheosph.scene.schema.PressureConfig``:
        ``eta``, ``min_iterations``, ``max_iterations``, ``divergence_min_iterations``,
        ``divergence_eta``, ``warm_start``, ``warm_start_factor``) over wall particles with the
        wall-wall density ``rho_wall_static`` (Nb,) [kg/m^3], reporting the fluid pressure
        times ``pressure_scale``; the other parameters at their defaults."""
        return cls(rho_wall_static, cfg.eta, cfg.min_iterations, cfg.max_iterations, cfg.warm_start,
                   warm_start_factor=cfg.warm_start_factor,
                   divergence_min_iterations=cfg.divergence_min_iterations, divergence_eta=cfg.divergence_eta,
                   pressure_scale=pressure_scale)

    def attach(self, state):
        """Attach the per-particle warm start to ``state`` (``ParticleState.attach``), so that
        a re-sort of the particles moves it too."""
        state.attach(self, "_warm")

    def prepare(self, d, rho, rho0):
        """Per-step set-up: wall densities and the diagonal of every row (for the fluid rows
        from ``d.alpha``, Eq. 21). Called once per step, before ``solve_divergence`` and
        ``solve``. The wall rows are those of the step's active wall particles (``d.active``)."""
        alpha = d.alpha
        nf, nb = d.n, d.xb.shape[0]
        ntot = nf + nb
        if ntot > self._cap or nf != self._n:
            self._cap = max(ntot + ntot // 8, self._cap)
            for name in ("_pi", "_dpi", "_drho", "_err", "_rho", "_inv_diag", "_pi_div", "_diag_b"):
                setattr(self, name, np.zeros(self._cap))
            if self.warm_start and self._warm.shape[0] != nf:
                self._warm = np.zeros(nf)
            self._n = nf
        self._m = ntot
        self._divergence_step = False  # set by this step's solve_divergence, read by its solve
        self._kept = self._active  # the walls whose stored values may be non-zero
        self._active = d.boundary_index()
        rho_all, inv_diag, diag_b = self._rho[:ntot], self._inv_diag[:ntot], self._diag_b[:nb]
        rho_all[:nf] = rho
        self._pi_div[:ntot] = 0.0
        static_b = self.rho_wall_static[self._active]
        wall_density(d.x, d.xb, d.bf_start, d.bf_idx, d.m, d.h, d.W, d.period, static_b, rho_all[nf:])
        # fluid rows: 1 / diag = alpha / rho
        np.divide(alpha, rho, out=inv_diag[:nf])
        wall_diagonal(d.x, d.xb, d.bf_start, d.bf_idx, d.m, d.h, d.dW, d.period, diag_b)
        covered = (rho_all[nf:] - static_b) >= self.wall_coverage * rho0
        ok = covered & (diag_b > 0.0)
        inv_diag[nf:] = np.where(ok, 1.0 / np.where(ok, diag_b, 1.0), 0.0)

    def wall_pressure(self, out):
        """Write the wall particles' pressure p_b = pi_b rho_b^2 [Pa] of the last solve into ``out``
        (0 for wall particles that took no part)."""
        nf, ntot = self._n, self._m
        out[self._kept] = 0.0
        out[self._active] = (self.pi_wall[self._active] + self._pi_div[nf:ntot]) * self._rho[nf:ntot] ** 2

    def _update(self, d, v, dt, pi):
        """v -= dt D^T pi: the velocity correction of stiffness ``pi`` (fluid and wall rows), in one pass."""
        nf = d.n
        pressure_accel_walls(d.x, pi[:nf], pi[nf:], d.xb, *d.fluid_gradient_lists, d.m, d.psi_b, d.period, v,
                             dt, True)

    def _warm_start(self, d, v, dt, pi):
        """pi = factor * (last step's fluid and wall stiffness), rows not taking part left at
        0, and its velocity correction applied."""
        nf, ntot = d.n, self._m
        pi[:nf] = self.warm_start_factor * self._warm
        pi[nf:] = self.warm_start_factor * self.pi_wall[self._active]
        pi[self._inv_diag[:ntot] == 0.0] = 0.0
        self._update(d, v, dt, pi)

    def _keep(self, d, pi):
        """Store the density solve's stiffness: per fluid particle (warm start only) and per
        wall particle; only the walls active in the last or this step are touched."""
        nf = d.n
        if self.warm_start:
            self._warm[:] = pi[:nf]
        self.pi_wall[self._kept] = 0.0
        self.pi_wall[self._active] = pi[nf:]

    def _iterate(self, d, v, rho, density, dt, rho0, pi, min_iterations, eta, known=False, first=None):
        """Jacobi iterations to the average compression ``eta``; ``known``: self._drho already
        holds D v (first evaluation skipped); ``first``: the first evaluation of D v, called as
        ``first(fluid_rows, wall_rows)`` instead of ``divergence_all``."""
        nf = d.n
        ntot = self._m
        drho, err, dpi, inv_diag = self._drho[:ntot], self._err[:ntot], self._dpi[:ntot], self._inv_diag[:ntot]
        args = (d.xb, *d.pressure_lists, d.m, d.psi_b, d.period)
        it = 0
        while True:
            if first is not None:
                first(drho[:nf], drho[nf:])
                first = None
            elif not known:
                divergence_all(d.x, v, *args, drho[:nf], drho[nf:])
            known = False
            avg = _stiffness_increment(rho, drho, inv_diag, dt, rho0, nf, density, err, dpi) / max(nf, 1)
            converged = avg <= eta
            if (converged and it >= min_iterations) or it >= self.max_iterations:
                break
            pi += dpi
            self._update(d, v, dt, dpi)
            it += 1
        return ProjectionResult(it, avg, float(err[:nf].max()) if nf else 0.0, converged)

    def solve_divergence(self, d, v, dt, rho0, first=None) -> ProjectionResult:
        """Remove the compressive velocity divergence of ``v`` (N,3) [m/s] in place (DFSPH's
        divergence-free solve: the same iteration without the static density error).
        ``first(fluid_rows, wall_rows)``, when given, writes D v of ``v`` as it is on entry
        into the two arrays [kg/(m^3 s)] in place of the solve's first evaluation (a caller
        that sweeps the same pairs and velocities anyway: ``ImplicitViscosity.begin_step``)."""
        ntot = self._m
        pi = self._pi_div[:ntot]
        pi[:] = 0.0
        res = self._iterate(d, v, self._rho[:ntot], False, dt, rho0, pi, self.divergence_min_iterations,
                            self.divergence_eta, first=first)
        self._divergence_step = True  # self._drho holds D v of the final v
        return res

    def solve(self, d, rho, v, p, dt, rho0, shift=None) -> ProjectionResult:
        """Correct the velocities ``v`` (N,3) [m/s] in place so the predicted density stays
        within ``eta`` of ``rho0`` [kg/m^3]; write the fluid pressure ``p`` (N,) [Pa] in place:
        rho^2 times the stiffness of this solve plus that of this step's divergence solve.

        ``shift`` (3,) [m/s]: the uniform velocity change (dt times gravity) applied to ``v``
        since this step's ``solve_divergence``; the first density prediction is then that
        solve's last one plus D(shift), which needs the wall pairs only (one sweep less)."""
        nf, ntot = d.n, self._m
        pi = self._pi[:ntot]
        pi[:] = 0.0
        # warm start when the last step iterated past the minimum, and then for up to 16 steps
        # before a cold step looks again: where the minimum suffices, its extra sweep (applying
        # it, and a full first prediction) costs more than it saves
        warm = self.warm_start and (self._last_iterations > self.min_iterations or 0 < self._warm_streak < 16)
        self._warm_streak = self._warm_streak + 1 if warm else 0
        known = shift is not None and self._divergence_step and not warm
        if known:
            add_divergence_of_uniform(d.x, d.xb, d.fb_start, d.fb_idx, d.fb_f, d.bf_start, d.bf_idx, d.bf_f, d.m,
                                      d.psi_b, d.period, np.asarray(shift, dtype=np.float64),
                                      self._drho[:nf], self._drho[nf:ntot])
        self._divergence_step = False
        if warm:
            self._warm_start(d, v, dt, pi)
        res = self._iterate(d, v, self._rho[:ntot], True, dt, rho0, pi, self.min_iterations, self.eta, known)
        self._last_iterations = res.iterations
        self._keep(d, pi)
        # The pressure is the multiplier of the whole step's velocity correction: the
        # divergence solve's share belongs to it too (without it, p in a tank at rest came
        # out 5-10 % below rho g (H - z), the divergence solve carrying the rest).
        # Reported times the lattice's gradient normalisation (pressure_scale): the force of
        # a linear pressure is that factor too strong on the lattice, so the multiplier that
        # balances gravity came out 2 % below rho0 g (H - z) (measured in a tank at rest).
        np.multiply(pi[:nf] + self._pi_div[:nf], self.pressure_scale * rho * rho, out=p)
        return res

    def checkpoint_state(self) -> dict:
        """What the next step reads of this solver's history (arrays): the wall stiffness and
        the fluid warm start, the walls active in the last step, and the warm-start counters."""
        return {"pi_wall": self.pi_wall, "warm": self._warm, "active": self._active,
                "counters": np.array([self._last_iterations, self._warm_streak], dtype=np.int64)}

    def restore_state(self, state: dict) -> None:
        """Undo ``checkpoint_state`` (copies); the scratch arrays are rebuilt by ``prepare``."""
        self.pi_wall = np.array(state["pi_wall"], dtype=np.float64)
        self._warm = np.array(state["warm"], dtype=np.float64)
        self._active = np.array(state["active"], dtype=np.int64)
        self._last_iterations, self._warm_streak = (int(a) for a in state["counters"])
        self._n = -1
