"""Explicit viscous update v <- v + dt (1/rho) div(sigma(v)) (paper Eq. 10), with the same
pair operator as the implicit solve.

Stable only for dt below the viscous limit dt < C rho h^2 / mu (``viscous_dt_limit``).
"""

import math

import numpy as np
from numba import njit, prange

from .._numba import PARALLEL
from ..rheology.shear import frob6
from ..sph import laplacian_viscous_accel, morris_lattice_scale, strain_rate
from ..sph.viscous import (corrected_shear_rate, laplacian_local_scale, laplacian_local_scale_transpose,
                           transpose_stress_accel, transpose_stress_packed)


@njit(**PARALLEL)
def _shear_rate_of_rows(gamma, gamma_dot):
    """gamma_dot = sqrt(gamma : gamma) [1/s] of strain-rate 6-vectors ``gamma``, written into
    ``gamma_dot`` (the in-place, parallel form of ``rheology.shear_rate_from_strain``)."""
    for i in prange(gamma.shape[0]):
        gamma_dot[i] = frob6(gamma[i, 0], gamma[i, 1], gamma[i, 2], gamma[i, 3], gamma[i, 4], gamma[i, 5])


def viscous_dt_limit(h, rho0, mu_max, factor=0.025):
    """Largest stable explicit step [s]: factor * rho0 h^2 / mu_max (inf for mu_max = 0), for
    the support ``h`` [m], rest density ``rho0`` [kg/m^3] and largest viscosity ``mu_max``
    [Pa s]."""
    if mu_max <= 0.0:
        return math.inf
    return factor * rho0 * h * h / mu_max


def wall_face(wall_velocity, spacing):
    """Distance [m] of the no-slip wall face in front of the wall particles for the
    ``viscosity.wall_velocity`` choice: half the particle ``spacing`` [m] for
    ``"extrapolated"`` (``sph.wall_beta``), 0 (the mirror) for ``"mirrored"``."""
    return 0.5 * spacing if wall_velocity == "extrapolated" else 0.0


def normalise_and_transpose(d, rho, mu, grad, local, rho0, fallback, scale, acc_t, work=None):
    """The sweeps ahead of the viscous operator, shared by the explicit step and the implicit
    solve, in one traversal of the pairs where both are wanted: with ``local`` the Laplacian's
    local normalisation into ``scale`` (N,) (``sph.viscous.laplacian_local_scale``,
    ``fallback`` at free surfaces; ``rho0`` [kg/m^3] tells them); with a velocity gradient
    ``grad`` (N, 9) [1/s] (None: none) the deferred (grad v)^T acceleration of ``mu`` [Pa s]
    into ``acc_t`` (N, 3) [m/s^2] (``sph.viscous.transpose_stress_accel``; without ``local``,
    where the step stores its pair gradients and ``work`` (N, ``sph.viscous.PACKED_COLUMNS``)
    is given, ``transpose_stress_packed``)."""
    args = (d.xb, *d.fluid_factor_lists, d.m, d.vol_b, d.h, d.period, rho0, fallback, scale)
    if local and grad is not None:
        laplacian_local_scale_transpose(d.x, rho, mu, grad, d.xb, *d.fluid_gradient_lists, d.m, d.vol_b, d.h, d.period,
                                        rho0, fallback, scale, acc_t)
    elif local:
        laplacian_local_scale(d.x, rho, *args)
    elif grad is not None and work is not None and d.ff_g.shape[1] != 0 and work.shape[0] == d.n:
        transpose_stress_packed(rho, mu, grad, d.ff_start, d.ff_idx, d.ff_g, d.m, work, acc_t)
    elif grad is not None:
        transpose_stress_accel(d.x, rho, mu, grad, d.ff_start, d.ff_idx, d.ff_f, d.m, d.period, acc_t)


class ExplicitViscosity:
    """Explicit viscous step.

    Parameters
    ----------
    wall : float
        Wall friction factor: 1 = no-slip walls, 0 = walls exert no viscous force.
    model : rheosph.rheology model or None
        None: the particles' ``mu`` field is used as it is (constant viscosity). Otherwise
        mu = dynamic_factor * model(gamma_dot) with the shear rate of the current velocity
        (the explicit baseline of Andrade et al. 2014).
    dynamic_factor : float
        rho0 when the model gives kinematic viscosity [m^2/s], 1 when dynamic [Pa s].
    scale : float
        Lattice normalisation of the pair Laplacian (``sph.morris_lattice_scale``).
    normalisation : "local" or "lattice"
        local: the pair Laplacian normalised on each particle's present arrangement
        (``sph.viscous.laplacian_local_scale``, ``scale`` at free surfaces); lattice: ``scale``
        everywhere.
    rho0 : float
        Rest density [kg/m^3] (the local normalisation's free-surface test).
    operator : "stress" or "morris"
        With the Laplacian form: add the (grad v)^T part of the generalized-Newtonian stress
        (``sph.viscous.transpose_stress_accel``) or not.
    wall_face : float
        Distance [m] of the wall face in front of the wall particles (half the particle
        spacing): the wall velocity extrapolated by distance (``sph.wall_beta``); 0: mirrored.
    """

    def __init__(self, wall=1.0, model=None, dynamic_factor=1.0, scale=1.0, normalisation="local",
                 rho0=1000.0, operator="morris", wall_face=0.0):
        self.wall = float(wall)
        self.wall_face = float(wall_face)
        self.scale = float(scale)
        self.normalisation = normalisation
        self.rho0 = float(rho0)
        self.operator = operator
        self.model = model
        self.dynamic_factor = float(dynamic_factor)
        self._n = -1

    #: the step is explicit: stable below ``time_step_limit`` only
    implicit = False

    @classmethod
    def from_config(cls, cfg, material, spacing, h, kernel):
        """The explicit step of a ``[viscosity]`` table ``cfg`` (``rheosph.scene.schema.
        ViscosityConfig``: ``wall_friction``, ``normalisation``, ``wall_velocity``,
        ``operator``) for the ``[material]`` table ``material`` (its rest density, viscosity
        model and unit), on a lattice of ``spacing`` [m] with support ``h`` [m] and kernel id
        ``kernel``. Without a rheology model mu stays the particles' (constant) viscosity and
        the operator is the pair Laplacian alone; with one, mu follows the shear rate and the
        operator is ``cfg.operator``, as in the implicit solve, so that the two differ only in
        the time integration (the paper's Table 3 comparison)."""
        rheology = material.rheology is not None
        return cls(cfg.wall_friction, model=material.viscosity_model() if rheology else None,
                   dynamic_factor=material.dynamic_factor(), scale=morris_lattice_scale(spacing, h, kernel),
                   normalisation=cfg.normalisation, rho0=float(material.density),
                   operator=cfg.operator if rheology else "morris", wall_face=wall_face(cfg.wall_velocity, spacing))

    def time_step_limit(self, h, rho0, mu_max):
        """Largest stable step [s] of this explicit update, ``viscous_dt_limit`` (support ``h``
        [m], rest density ``rho0`` [kg/m^3], largest viscosity ``mu_max`` [Pa s])."""
        return viscous_dt_limit(h, rho0, mu_max)

    def _scratch(self, n):
        if n != self._n:
            # the strain-rate tensor only with a model (mu from the shear rate); a Newtonian
            # step needs the shear rate alone (for the output)
            self._gamma = np.zeros((n, 6 if self.model is not None else 1))
            self._acc = np.zeros((n, 3))
            self._scale = np.full(n, self.scale)
            stress = self.operator == "stress"
            self._grad = np.zeros((n if stress else 0, 9))
            self._acc_t = np.zeros((n if stress else 0, 3))
            self._n = n

    def attach(self, state):
        """Nothing carried per particle: the fields ``a_visc`` and ``grad_v`` stay without rows."""

    def apply(self, d, v, rho, mu, gamma_dot, dt, shear_rate=True, grad_v=None, a_visc=None):
        """Update ``v`` in place; write the shear rate ``gamma_dot`` [1/s] in place.

        ``shear_rate=False``: where the step itself does not need the shear rate (a
        constant viscosity with the Laplacian form) ``gamma_dot`` is left as it is, which
        saves a sweep over the pairs; the caller asks for it on the steps whose fields are
        read. ``operator = "stress"`` (Laplacian form): the corrected velocity gradient gives the
        shear rate, mu and the (grad v)^T part of the stress, as in the implicit solve.
        ``grad_v``, ``a_visc``: unused (the implicit solve's carried state). Returns
        ``(iterations, residual)`` = (0, 0.0): nothing is solved.
        """
        self._scratch(d.n)
        tensor = self._gamma.shape[1] > 1  # the step itself uses the strain rate (always with a model)
        stress = self._grad.shape[0] > 0
        if stress:
            corrected_shear_rate(d.x, v, rho, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b,
                                 d.vol_b, self.wall, d.period, True, gamma_dot, self._grad, self.wall_face)
            if self.model is not None:
                mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)
        elif tensor or shear_rate:
            strain_rate(d.x, v, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, self.wall, d.period, self._gamma)
            if not tensor:
                gamma_dot[:] = self._gamma[:, 0]
            else:
                _shear_rate_of_rows(self._gamma, gamma_dot)
                mu[:] = self.dynamic_factor * self.model.viscosity(gamma_dot)
        if np.any(mu):
            normalise_and_transpose(d, rho, mu, self._grad if stress else None, self.normalisation == "local",
                                    self.rho0, self.scale, self._scale, self._acc_t)
            laplacian_viscous_accel(d.x, v, rho, mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b,
                                    self.wall, d.h, d.period, self._acc, self._scale, self.wall_face)
            if stress:
                self._acc += self._acc_t
            v += dt * self._acc
        return 0, 0.0
