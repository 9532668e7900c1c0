"""Implicit viscosity solver (paper Sec. 5, Algorithm 2): v(t+dt) = v** + dt/rho div(sigma(v(t+dt))),
sigma = mu(gamma_dot) (grad v + grad v^T).

The viscosity of each particle comes from its shear rate through the rheology model
(Eq. 3 for Carreau-Yasuda); by default the shear rate is that of the previous step's solved
velocity with the renormalised gradient (``sph.viscous.corrected_shear_rate``), taken at the
start of the step at its positions, in the divergence solve's first sweep
(``begin_step``). The viscous
acceleration is split as div(sigma) = div(mu grad v) + div(mu grad v^T):

* div(mu grad v): the Morris et al. 1997 pair form
  a_i = sum_j (s_i + s_j)/2 m (mu_i + mu_j) / (rho_i rho_j) (x_ij . gradW_ij) / (r_ij^2 + eps h^2) v_ij
  plus a no-slip wall term (``sph.laplacian_viscous_accel``; s_i its normalisation on the
  present arrangement, ``sph.viscous.laplacian_local_scale``), implicit;
* div(mu grad v^T) (``viscosity.operator = "stress"``, the default): from the previous
  step's corrected velocity gradient, on the right-hand side (deferred;
  ``sph.viscous.transpose_stress_accel``). In the step the local normalisation comes from
  its first sweep (``begin_step``, with the velocity gradient) and this term from one
  sweep over packed per-particle rows (``transpose_stress_packed``, where the step stores
  its pair gradients); otherwise both from ``laplacian_local_scale_transpose``.

For the new velocity u the system

    A u = u - dt L_mu u = v** + dt a_T + dt c     (c: moving walls' share)

is symmetric positive definite (the pair weights are symmetric in i and j, and m L_mu is a
weighted graph Laplacian), so it is solved by conjugate gradients with its exact Jacobi
diagonal, in Numba kernels. One pass per Picard update stores the matrix as one float32
weight per fluid pair and five numbers per particle for the wall term
(``sph.viscous.laplacian_assemble``), and each application of A is then a gather of the
neighbours' velocities (``laplacian_apply``; on the paper's column about 0.25 ms a call on 2
threads, against 0.7-1.1 ms for recomputing the weights, measured). CG starts from v** + dt
(the last step's implicit viscous acceleration) and stops when the residual is ``tolerance``
times the residual of u = b, the size of the step's viscous correction, or at most
``ROUNDOFF_FLOOR`` |b|. mu is frozen per Picard update; ``nonlinear_iterations`` > 1
re-evaluates mu(gamma_dot) (and grad v) with the new velocity and solves again.

Paper deviations. (1) Divergence: the strain-rate form of Eq. 10 written as the adjoint of
the gradient (A = M + dt G^T mu G, also symmetric; now ``tests/naive.py``) was tried first:
two first-derivative operators cannot see a velocity that alternates between particle
layers, and in a Poiseuille channel the solve returned a zig-zag profile four times too
fast with the wall layer slipping (measured). The pair form sees every pair's velocity
difference; the (grad v)^T part it leaves out has no second derivative of v for an
incompressible flow (grad mu . grad v^T), so deferring it keeps the matrix SPD without a
viscous step limit. (2) Linearisation (Eq. 24-26): the paper differentiates mu(gamma) gamma
as if mu were a pure power law, n K (mu0 - mu_inf) gamma^(n-1); rheosph keeps the exact
model and freezes mu per Picard update, which keeps A symmetric positive definite.
"""

import math

import numpy as np

from ..linalg import combine, conjugate_gradient, dot, residual
from ..sph import laplacian_viscous_accel, morris_lattice_scale, strain_rate
from ..sph.viscous import (PACKED_COLUMNS, corrected_shear_rate, divergence_and_shear_rate, laplacian_apply,
                           laplacian_assemble)
from .explicit import normalise_and_transpose, wall_face

#: CG also stops once |b - A u| <= ROUNDOFF_FLOOR |b|: a viscous correction that small is the
#: rounding of the velocities, not flow. On the paper's free-falling column the correction was
#: 1e-14 |b| (median over 1000 steps), and the solve made 5 iterations a step to shrink it by
#: ``tolerance`` (docs/performance.md); a sheared flow's correction is many orders above it
ROUNDOFF_FLOOR = 1e-12

#: the first sweep's ``scale`` argument when it is not to compute the local normalisation
_NO_SCALE = np.zeros(0)
#: ``laplacian_assemble``'s ``pair_w`` where the step stores no geometric weights
_NO_WEIGHTS = np.zeros(0, dtype=np.float32)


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
    wall_face : float
        Distance [m] of the wall face in front of the wall particles (half the particle
        spacing): the wall velocity is extrapolated by distance to a no-slip point on the face
        (``sph.wall_beta``); 0: the tangential velocity is mirrored.
    """

    def __init__(self, model, dynamic_factor=1.0, tolerance=1e-6, max_iterations=300, nonlinear_iterations=1,
                 wall=1.0, scale=1.0, shear_rate="corrected", normalisation="local", rho0=1000.0, operator="stress",
                 warm_start=True, wall_face=0.0):
        self.wall_face = float(wall_face)
        self.scale = float(scale)  # morris_lattice_scale: everywhere ("lattice"), or where the local one is not defined
        self.normalisation = normalisation
        self.rho0 = float(rho0)
        self.operator = operator
        self.warm_start = bool(warm_start)
        self.shear_rate = shear_rate
        self._zero = np.zeros((0, 3))
        self.model = model
        self.dynamic_factor = float(dynamic_factor)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.nonlinear_iterations = int(nonlinear_iterations)
        self.wall = float(wall)
        self._n = -1
        self._weight = np.zeros(0, dtype=np.float32)  # the stored pair weights of A (``_assemble``)
        self._begun = False  # ``begin_step`` wrote this step's shear rate (and gradient)
        self._scaled = False  # ``begin_step`` wrote this step's local normalisation too
        self._work = np.zeros((0, PACKED_COLUMNS))  # ``transpose_stress_packed``'s rows

    #: the solve is implicit: no viscous limit on the step (``time_step_limit``)
    implicit = True
    #: the step stores each fluid pair's geometric Morris weight with its kernel gradient
    #: (``sph.within_support``), from which ``_assemble`` builds the matrix without the
    #: neighbours' positions and divisions
    pair_weights = True

    @classmethod
    def from_config(cls, cfg, material, spacing, h, kernel):
        """The solve of a ``[viscosity]`` table ``cfg`` (``rheosph.scene.schema.ViscosityConfig``:
        ``tolerance``, ``max_iterations``, ``nonlinear_iterations``, ``wall_friction``,
        ``shear_rate``, ``normalisation``, ``operator``, ``warm_start``, ``wall_velocity``) for
        the ``[material]`` table ``material`` (its rest density, viscosity model and unit), on
        a lattice of ``spacing`` [m] with support ``h`` [m] and kernel id ``kernel``."""
        return cls(material.viscosity_model(), material.dynamic_factor(), cfg.tolerance, cfg.max_iterations,
                   cfg.nonlinear_iterations, cfg.wall_friction, scale=morris_lattice_scale(spacing, h, kernel),
                   shear_rate=cfg.shear_rate, normalisation=cfg.normalisation, rho0=float(material.density),
                   operator=cfg.operator, warm_start=cfg.warm_start, wall_face=wall_face(cfg.wall_velocity, spacing))

    def time_step_limit(self, h, rho0, mu_max):
        """inf [s]: the implicit solve sets no viscous limit on the step (A is symmetric
        positive definite at any dt; the arguments are those of
        ``ExplicitViscosity.time_step_limit``)."""
        return math.inf

    def _scratch(self, n):
        if n != self._n:
            self._gamma = np.zeros((n, 1))  # the shear rate is wanted, not the tensor
            self._acc = np.zeros((n, 3))
            self._acc_t = np.zeros((n, 3))
            self._diag = np.zeros((n, 3))
            self._scale = np.full(n, self.scale)
            self._b = np.zeros((n, 3))
            self._v0 = np.zeros((n, 3))
            self._r = np.zeros((n, 3))
            self._p = np.zeros((n, 3))
            self._au = np.zeros((n, 3))
            self._au2 = np.zeros((n, 3))
            self._wall_coef = np.zeros((n, 5))
            self._n = n

    def _strain(self, d, u, rho, grad=None, out=None, divergence=None, scale=None):
        """The shear rate of ``u`` into ``out`` (default ``self._gamma``); with ``grad`` (N, 9,
        or no rows) also the corrected velocity gradient (the corrected shear rate is then used
        whatever ``shear_rate`` says); with ``divergence`` = ``(fluid_rows, wall_rows)`` also D v
        of the pressure solve, in the same sweep (``sph.viscous.divergence_and_shear_rate``),
        and with ``scale`` (N,) there the Laplacian's local normalisation as well."""
        if self.shear_rate == "corrected" or grad is not None:
            head = (d.x, u, rho, d.xb, d.vb, d.wb)
            tail = (d.m, d.psi_b, d.vol_b, self.wall, d.period, True, self._gamma[:, 0] if out is None else out,
                    np.zeros((0, 9)) if grad is None else grad, self.wall_face)
            if divergence is None:
                corrected_shear_rate(*head, *d.fluid_factor_lists, *tail)
            else:
                fluid_rows, wall_rows = divergence
                # the step's first sweep: from the stored gradients where the step has them
                divergence_and_shear_rate(*head, *d.fluid_gradient_lists, *tail, fluid_rows, d.bf_start, d.bf_idx,
                                          d.bf_f, wall_rows, _NO_SCALE if scale is None else scale, d.h,
                                          self.rho0, self.scale)
            return
        strain_rate(d.x, u, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, self.wall, d.period, self._gamma)

    def _wall_drive(self, d, rho, mu):
        """c = a_mu(0) [m/s^2] into ``self._acc``: the pair form of the viscous acceleration of a
        fluid at rest between the moving walls (velocity ``d.vb``, rotation ``d.wb``), the affine
        part of a_mu(u) = L u + c that the stored matrix (static walls) leaves out."""
        laplacian_viscous_accel(d.x, self._zero, rho, mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m,
                                d.psi_b, self.wall, d.h, d.period, self._acc, self._scale, self.wall_face)
        return self._acc

    def _assemble(self, d, rho, mu, dt):
        """A = I - dt L_mu (static walls) stored for ``_operator``, and diag(A), CG's
        preconditioner, into ``self._diag`` (``sph.viscous.laplacian_assemble``; from the
        pairs' geometric weights where the step stores them, ``d.ff_g``'s fourth row)."""
        npairs = d.ff_idx.shape[0]
        if self._weight.shape[0] < npairs:
            self._weight = np.zeros(int(1.25 * npairs) + 16, dtype=np.float32)
        laplacian_assemble(d.x, rho, mu, d.xb, *d.fluid_factor_lists, d.m, d.psi_b, self.wall, d.h, d.period, dt,
                           self._scale, self.wall_face, self._weight, self._wall_coef, self._diag,
                           d.ff_g[3] if d.ff_g.shape[0] > 3 else _NO_WEIGHTS)

    def _operator(self, d, u, dt, out=None):
        """A u = u - dt a_mu(u) into ``out`` (default ``self._au``; the matrix of the solve, as
        ``_assemble`` stored it for this ``dt``, applied)."""
        out = self._au if out is None else out
        laplacian_apply(u, d.ff_start, d.ff_idx, self._weight, self._wall_coef, dt, out)
        return out

    @property
    def gradient_at_start(self) -> bool:
        """Whether the step's mu (and the deferred (grad v)^T stress) comes from the shear rate
        of the velocity the step starts with (``begin_step``): with the corrected shear rate
        or the stress operator; otherwise ``apply`` takes the shear rate of v** itself."""
        return self.shear_rate == "corrected" or self.operator == "stress"

    def begin_step(self, d, v, rho, gamma_dot, grad_v, divergence=None):
        """Before the step changes ``v`` (N, 3) [m/s] (the last step's solved velocity, now at
        the step's positions): its corrected shear rate into ``gamma_dot`` [1/s] and, for the
        stress operator, its velocity gradient into ``grad_v`` (N, 9) [1/s], which this step's
        ``apply`` then reads (and does not compute again at its end). ``divergence`` =
        ``(fluid_rows, wall_rows)``: also D v of the pressure solve into them, in the same
        sweep (``sph.viscous.divergence_and_shear_rate``; the divergence solve's
        ``first``), and with the local normalisation the Laplacian's scale of the step's
        positions, so that ``apply``'s sweep before the matrix computes the deferred stress
        alone."""
        grad = grad_v if self.operator == "stress" and grad_v is not None and grad_v.shape[0] == d.n \
            else np.zeros((0, 9))  # no rows: the corrected shear rate alone
        self._scratch(d.n)
        self._scaled = divergence is not None and self.normalisation == "local"
        self._strain(d, v, rho, grad, gamma_dot, divergence, self._scale if self._scaled else None)
        self._begun = True

    def update_viscosity(self, d, u, rho, mu, gamma_dot):
        """mu = factor * model(gamma_dot(u)) [Pa s] and gamma_dot [1/s], in place."""
        self._scratch(d.n)
        self._strain(d, u, rho)
        gamma_dot[:] = self._gamma[:, 0]
        mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)

    def attach(self, state):
        """Size the particle fields this solve carries from step to step: the warm start
        ``a_visc`` and the velocity gradient ``grad_v`` (``ParticleState`` leaves them without
        rows for the solvers that carry nothing)."""
        n = state.n
        if state.grad_v.shape[0] != n:
            state.grad_v = np.zeros((n, 9))
        if state.a_visc.shape[0] != n:
            state.a_visc = np.zeros((n, 3))

    def apply(self, d, v, rho, mu, gamma_dot, dt, shear_rate=True, grad_v=None, a_visc=None):
        """Replace ``v`` (v**, N x 3) [m/s] by v(t + dt) in place; write ``mu`` [Pa s] (the one the
        step used) and ``gamma_dot`` [1/s] (of the solved velocity with the corrected shear
        rate, else of the last Picard update). ``grad_v`` (N, 9) [1/s]: in, the last step's
        corrected velocity gradient, which gives the deferred (grad v)^T stress of
        ``operator = "stress"``; out, that of the solved velocity. After ``begin_step`` (the
        stepper's order) ``gamma_dot`` and ``grad_v`` are left as it wrote them: those of the
        velocity the step started with, from which ``mu`` came. ``a_visc`` (N, 3) [m/s^2]: in,
        the last step's viscous acceleration (the warm start u0 = v** + dt a_visc); out, this
        step's. Returns (CG iterations summed over the Picard updates, final residual relative
        to the stopping scale: |b - A v**|, the size of the viscous correction, or
        ``ROUNDOFF_FLOOR`` |b| / tolerance where that is larger; where the warm start already
        met the floor, relative to the floor's scale, which bounds it from above)."""
        n = d.n
        self._scratch(n)
        b, r, p = self._b, self._r, self._p
        self._v0[:] = v  # v**
        u = v
        total = 0
        rel = 0.0
        stress = self.operator == "stress" and grad_v is not None
        moving = self.wall != 0.0 and bool(np.any(d.vb))
        if moving and self._zero.shape[0] != n:
            self._zero = np.zeros((n, 3))
        for k in range(self.nonlinear_iterations):
            if k == 0 and (self.shear_rate == "corrected" or stress):
                # mu from the shear rate of the last step's solved velocity (written below):
                # v** carries this step's explicit body-force kick, which the wall's
                # mirrored velocity turns into a spurious wall shear (measured: the wall
                # layer's shear rate of a power-law channel came out 1.6 times too high)
                mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)
            else:
                self.update_viscosity(d, u, rho, mu, gamma_dot)
                if stress:
                    self._strain(d, u, rho, grad_v)
            if not np.any(mu):
                if k == 0:
                    b[:] = u  # no viscosity: u = v**, and no viscous acceleration
                break
            # the local normalisation on the first Picard update only (mu does not enter it),
            # unless ``begin_step`` computed it in the step's first sweep
            local = k == 0 and self.normalisation == "local" and not self._scaled
            if stress and not local and d.ff_g.shape[1] != 0 and self._work.shape[0] != n:
                self._work = np.zeros((n, PACKED_COLUMNS))
            normalise_and_transpose(d, rho, mu, grad_v if stress else None, local, self.rho0, self.scale,
                                    self._scale, self._acc_t, self._work)
            if stress:
                # the (grad v)^T part, deferred: from the last gradient, on the right-hand side
                combine(b, self._v0, dt, self._acc_t)
            else:
                b[:] = self._v0
            if moving:
                # moving walls: a_mu(u) = L u + c with c = a_mu(0) at the walls' velocity
                b += dt * self._wall_drive(d, rho, mu)
            warm = k == 0 and self.warm_start and a_visc is not None and a_visc.shape[0] == n
            if k == 0:
                if warm:
                    combine(u, b, dt, a_visc)  # the warm start v** + dt a_visc
                else:
                    u[:] = b
            self._assemble(d, rho, mu, dt)
            # the scale of the stopping rule: the residual of u = b, |dt a_mu(b)| (+ the deferred part)
            rr = None
            floor = ROUNDOFF_FLOOR * math.sqrt(dot(b, b))  # the rounding floor of the residual
            if warm:
                # the start's residual first: where it already meets the rounding floor, which
                # every stopping scale allows, the solve ends without A b (its scale)
                rr = residual(b, u, self._operator(d, u, dt), r)
                if floor > 0.0 and rr <= floor * floor:
                    rel = math.sqrt(rr) * self.tolerance / floor  # over the floor's scale: at least the true one's
                    continue
                # |b - A b|^2, the residual written over A b itself: r keeps the start's for CG
                ab = self._operator(d, b, dt, self._au2)
                rr0 = residual(b, b, ab, ab)
            else:
                rr0 = residual(b, b, self._operator(d, b, dt), r)
                if k == 0:
                    rr = rr0  # u = b: r holds the start's residual already
            if rr0 == 0.0:
                if k == 0:
                    u[:] = b
                break
            # the stopping scale: the correction, or the rounding floor where that is larger
            scale = max(math.sqrt(rr0), floor / self.tolerance)
            res = conjugate_gradient(lambda y: self._operator(d, y, dt), b, u, lambda: self._diag, scale,
                                     self.tolerance, self.max_iterations, r, p, rr)
            it, rel = res.iterations, res.relative
            total += it
        if (self.shear_rate == "corrected" or stress) and not self._begun:
            # the shear rate (and gradient) of the solved velocity: the output's, and the next
            # step's (a stepper that calls ``begin_step`` has it computed there, one sweep less)
            self._strain(d, u, rho, grad_v if stress else None)
            gamma_dot[:] = self._gamma[:, 0]
        self._begun = self._scaled = False
        if a_visc is not None and a_visc.shape[0] == n:
            # the implicit part of the step's viscous acceleration, (u - b) / dt: the next warm start
            combine(a_visc, u, -1.0, b, 1.0 / dt)
        return total, rel
