"""Particle state as a structure of arrays, with a registry of fields.

Every per-particle array that must survive a re-sort (``permute``) or a
checkpoint is a registered field; solver scratch arrays are not (they live in
the solver objects and are rebuilt or re-sized each step). A solver array that is
kept from step to step (a warm start) is attached (``ParticleState.attach``), so that
the one ``permute`` re-sorts it too.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FieldSpec:
    """One registered per-particle field."""

    name: str
    components: int  # 1 for scalars, 3 for vectors
    unit: str
    output_name: str | None  # name in output frames, None if never written
    description: str


#: the fluid particle fields, in the order they are stored
FLUID_FIELDS = (
    FieldSpec("x", 3, "m", None, "position"),
    FieldSpec("v", 3, "m/s", "velocity", "velocity"),
    FieldSpec("rho", 1, "kg/m^3", "density", "summation density at the start of the last step"),
    FieldSpec("p", 1, "Pa", "pressure", "pressure of the last projection (rho * sum of k_i); warm start"),
    FieldSpec("mu", 1, "Pa s", "viscosity", "dynamic viscosity used in the last step"),
    FieldSpec("gamma_dot", 1, "1/s", "shear_rate", "shear rate sqrt(gamma:gamma) of the last step that "
              "computed it (every step, except a Newtonian explicit step nobody reads: Simulation.run)"),
    FieldSpec("grad_v", 9, "1/s", None, "velocity gradient d v_c / d x_d (row c), renormalised, of the velocity "
              "the last implicit step started with (the last solve's result, at that step's positions), "
              "which gave that step's mu and (grad v)^T stress (no rows unless the viscosity solver "
              "carries it: ImplicitViscosity.attach)"),
    FieldSpec("a_visc", 3, "m/s^2", None, "viscous acceleration of the last implicit solve; the next solve's "
              "warm start (no rows unless the viscosity solver carries it)"),
)


class ParticleState:
    """Fluid particles: ``x``, ``v`` (N,3) and ``rho``, ``p``, ``mu``, ``gamma_dot`` (N,), float64.

    Parameters
    ----------
    x, v : (N,3) array_like
        Initial positions [m] and velocities [m/s].
    rho0 : float
        Rest density [kg/m^3], the initial value of ``rho``.
    """

    fields = FLUID_FIELDS

    def __init__(self, x, v, rho0: float):
        x = np.array(x, dtype=np.float64, order="C").reshape(-1, 3)
        n = x.shape[0]
        self.x = x
        self.v = np.array(v, dtype=np.float64, order="C").reshape(n, 3)
        self.rho = np.full(n, float(rho0))
        self.p = np.zeros(n)
        self.mu = np.zeros(n)
        self.gamma_dot = np.zeros(n)
        # carried by the implicit viscosity only, which sizes them (ImplicitViscosity.attach):
        # 96 bytes a particle that the explicit path would keep for nothing
        self.grad_v = np.zeros((0, 9))
        self.a_visc = np.zeros((0, 3))
        self._attached = []  # (owner, attribute): solver arrays that follow a re-sort

    def attach(self, owner, name: str) -> None:
        """Register ``owner.<name>``, a per-particle array a solver keeps from step to step (a
        warm start), so that :meth:`permute` re-sorts it with the fields; an array not of the
        particles' length at that time (not sized yet, or unused) is left alone."""
        self._attached.append((owner, name))

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def permute(self, order: np.ndarray) -> None:
        """Reorder every registered field, and every attached solver array, by ``order``
        (new[k] = old[order[k]]); a field with no rows (not carried) stays empty."""
        for f in self.fields:
            a = getattr(self, f.name)
            if a.shape[0] == order.shape[0]:
                setattr(self, f.name, np.ascontiguousarray(a[order]))
        for owner, name in self._attached:
            a = getattr(owner, name)
            if a.shape[0] == order.shape[0]:
                setattr(owner, name, np.ascontiguousarray(a[order]))

    def point_data(self, names=None) -> dict:
        """Arrays for output frames, keyed by output name (velocity, density, ...)."""
        out = {}
        for f in self.fields:
            if f.output_name is None:
                continue
            if names is None or f.output_name in names:
                out[f.output_name] = getattr(self, f.name)
        return out

    def copy(self) -> "ParticleState":
        """A copy of the fields (no solver arrays attached)."""
        new = ParticleState.__new__(ParticleState)
        for f in self.fields:
            setattr(new, f.name, getattr(self, f.name).copy())
        new._attached = []
        return new


@dataclass
class BoundaryState:
    """Static boundary particles (Akinci et al. 2012).

    Attributes
    ----------
    x : (Nb,3) float64
        Positions [m].
    volume : (Nb,) float64
        V_b = 1 / sum_k W_bk [m^3].
    psi : (Nb,) float64
        rho0 * V_b [kg], the boundary particle's contribution to fluid density.
    p : (Nb,) float64
        Wall pressure [Pa] of the last projection (0 where no fluid covers the wall).
    v : (Nb,3) float64
        Wall velocity [m/s]: the particles keep their positions and carry the velocity of the
        wall's surface (a wall sliding along itself, a body of revolution turning about its
        axis); zero for static walls.
    omega : (Nb,3) float64
        Angular velocity vector of the wall's rigid motion [rad/s] (angular_velocity times the
        unit axis; zero for static and translating walls): the velocity of the wall's surface
        at a point y is v + omega x (y - x), used at the no-slip point in front of the particle.
    """

    x: np.ndarray
    volume: np.ndarray
    psi: np.ndarray
    p: np.ndarray = None
    v: np.ndarray = None
    omega: np.ndarray = None

    def __post_init__(self):
        if self.p is None:
            self.p = np.zeros(self.x.shape[0])
        if self.v is None:
            self.v = np.zeros((self.x.shape[0], 3))
        if self.omega is None:
            self.omega = np.zeros((self.x.shape[0], 3))

    @property
    def n(self) -> int:
        return self.x.shape[0]
