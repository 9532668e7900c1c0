"""Explicit weakly compressible pressure: the equation of state of the paper's Eq. 7, the
baseline the paper compares with (Andrade et al. 2014: no pressure projection).

L. F. de Souza Andrade, M. Sandim, F. Petronetto, P. Pagliosa, A. Paiva, "SPH fluids for
viscous jet buckling", SIBGRAPI 2014, doi:10.1109/SIBGRAPI.2014.19.

p_a = k max(rho_a - rho0, 0) for fluid and (covered) wall particles, applied once per step
with the same symmetric operator as the projection, a = -D^T (p / rho^2). Stable only for
dt below about 0.4 h / c with c = sqrt(k), and below the viscous limit when the viscosity
is explicit too.
"""

import numpy as np

from ..sph import pressure_accel_walls, wall_density
from .projection import ProjectionResult


class EquationOfState:
    """Weakly compressible pressure p = k (rho - rho0), clamped at 0 (paper Eq. 7).

    Parameters
    ----------
    rho_wall_static : (Nb,) float64
        Wall-wall part of the wall particles' density [kg/m^3].
    stiffness : float
        k [m^2/s^2] (= Pa per kg/m^3; the speed of sound is sqrt(k)).
    wall_coverage : float
        As for ``PressureProjection``.
    """

    divergence = False

    def __init__(self, rho_wall_static, stiffness, wall_coverage=0.08):
        self.rho_wall_static = np.ascontiguousarray(rho_wall_static, dtype=np.float64)
        self.stiffness = float(stiffness)
        self.wall_coverage = float(wall_coverage)

    @classmethod
    def from_config(cls, cfg, rho_wall_static):
        """The equation of state of a ``[pressure]`` table ``cfg``
        (``rheosph.scene.schema.PressureConfig``: its ``stiffness`` [m^2/s^2]) over wall
        particles with the wall-wall density ``rho_wall_static`` (Nb,) [kg/m^3]."""
        return cls(rho_wall_static, cfg.stiffness)

    def attach(self, state):
        """Nothing per particle is kept between steps."""

    def prepare(self, d, rho, rho0):
        self._active = d.boundary_index()
        self._static_b = self.rho_wall_static[self._active]
        self._rho_b = np.zeros(d.xb.shape[0])
        wall_density(d.x, d.xb, d.bf_start, d.bf_idx, d.m, d.h, d.W, d.period, self._static_b, self._rho_b)

    def solve(self, d, rho, v, p, dt, rho0, shift=None) -> ProjectionResult:
        """Apply the pressure acceleration of the equation of state to ``v``; write ``p`` [Pa]."""
        k = self.stiffness
        np.maximum(k * (rho - rho0), 0.0, out=p)
        covered = (self._rho_b - self._static_b) >= self.wall_coverage * rho0
        self._pb = np.where(covered, np.maximum(k * (self._rho_b - rho0), 0.0), 0.0)
        acc = np.zeros((d.n, 3))
        pressure_accel_walls(d.x, p / (rho * rho), self._pb / np.maximum(self._rho_b, 1e-12) ** 2, d.xb,
                             *d.fluid_gradient_lists, d.m, d.psi_b, d.period, acc)
        v += dt * acc
        err = np.maximum(rho - rho0, 0.0) / rho0
        return ProjectionResult(0, float(err.mean()) if d.n else 0.0, float(err.max()) if d.n else 0.0, True)

    def wall_pressure(self, out):
        out[:] = 0.0
        out[self._active] = self._pb
