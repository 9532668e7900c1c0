"""The discretisation a step works on: positions, neighbour lists, kernel, masses."""

from dataclasses import dataclass

import numpy as np

from .operators import grad_factors


@dataclass(frozen=True)
class Discretisation:
    """Arrays and constants every SPH operator of one step needs.

    Attributes
    ----------
    x : (N,3) float64
        Fluid positions [m] at the start of the step.
    xb : (Nb,3) float64
        Positions [m] of the boundary particles taking part in the step (those within
        reach of the fluid: ``active``).
    ff_start, ff_idx : CSR fluid-fluid neighbour lists. The step's lists leave out the
        self pair; the operators accept lists with it too (its gradient factor is 0).
    fb_start, fb_idx : CSR fluid-boundary neighbour lists.
    m : float
        Fluid particle mass [kg].
    psi_b : (Nb,) float64
        Boundary "masses" rho0 V_b [kg].
    vol_b : (Nb,) float64
        Boundary volumes V_b [m^3].
    h : float
        Kernel support radius [m].
    W, dW : int
        Kernel id (``rheosph.kernels.kernel_id``), the same for both.
    period : (3,) float64 or None
        Periodic lengths [m], 0 on non-periodic axes; None for a domain without periodic
        axes (the kernels then compile without the minimum image: ``sph.pair_offset``).
    bf_start, bf_idx : CSR boundary-fluid lists (fluid neighbours of each boundary
        particle).
    ff_f, fb_f, bf_f : float32 arrays, one per slot of the three lists
        Kernel-gradient factors dW(r)/r [1/m^5] of the pairs (``grad_factors``):
        gradW_ij = factor * x_ij.
    ff_g : (3, pairs) or (4, pairs) float32
        The fluid pairs' kernel gradients gradW_ij [1/m^4] (``within_support``), which the
        pressure solve's sweeps read instead of the factor and the neighbour's position;
        a fourth row, where the step asked for it, holds the pairs' geometric Morris weights
        f r^2 / (r^2 + MORRIS_EPS h^2) [1/m^3] (the implicit viscosity's matrix assembly);
        (3, 0), the default: not stored (the sweeps use the factors).
    active : (Nb,) int64
        Index of each of these boundary particles in the full ``BoundaryState``
        (None: all of them, in order).
    vb : (Nb, 3) float64
        Velocity of these boundary particles [m/s] (walls sliding in place; None: static).
    wb : (Nb, 3) float64
        Angular velocity vector [rad/s] of the rigid motion of each one's wall (None: zero), so
        that the wall's velocity anywhere is vb + wb x (x - x_b).
    alpha : (N,) float64
        The pressure solve's factor alpha_i (paper Eq. 21) [m^5/kg], written with the
        density by the step's density pass (``sph.density_alpha_walls``; zeros until then).
    """

    x: np.ndarray
    xb: np.ndarray
    ff_start: np.ndarray
    ff_idx: np.ndarray
    fb_start: np.ndarray
    fb_idx: np.ndarray
    m: float
    psi_b: np.ndarray
    vol_b: np.ndarray
    h: float
    W: int
    dW: int
    period: np.ndarray
    bf_start: np.ndarray = None
    bf_idx: np.ndarray = None
    ff_f: np.ndarray = None
    fb_f: np.ndarray = None
    bf_f: np.ndarray = None
    active: np.ndarray = None
    vb: np.ndarray = None
    wb: np.ndarray = None
    alpha: np.ndarray = None
    ff_g: np.ndarray = None

    def __post_init__(self):
        if self.ff_g is None:
            object.__setattr__(self, "ff_g", np.zeros((3, 0), dtype=np.float32))
        for name in ("vb", "wb"):
            if getattr(self, name) is None:  # a frozen dataclass: set through object
                object.__setattr__(self, name, np.zeros((self.xb.shape[0], 3)))
        if self.alpha is None:
            object.__setattr__(self, "alpha", np.zeros(self.x.shape[0]))

    @property
    def n(self) -> int:
        return self.x.shape[0]

    def boundary_index(self):
        """Index array of the step's boundary particles in the full boundary set."""
        return self.active if self.active is not None else np.arange(self.xb.shape[0])

    @classmethod
    def build(cls, x, xb, ff, fb, bf, m, psi_b, vol_b, h, kernel, period, active=None, ff_f=None, vb=None, wb=None,
              ff_g=None):
        """Bundle the lists (``NeighborList`` ff, fb, bf) and compute the pair factors
        (those of ff only when ``ff_f`` is not given; ``ff_g``: ff's gradients, if stored)."""
        if ff_f is None:
            ff_f = grad_factors(x, ff.start, ff.idx, x, h, kernel, period)
        fb_f = grad_factors(x, fb.start, fb.idx, xb, h, kernel, period)
        bf_f = grad_factors(xb, bf.start, bf.idx, x, h, kernel, period)
        return cls(x, xb, ff.start, ff.idx, fb.start, fb.idx, m, psi_b, vol_b, h, kernel, kernel, period,
                   bf.start, bf.idx, ff_f, fb_f, bf_f, active, vb, wb, ff_g=ff_g)

    @property
    def pressure_lists(self):
        """Lists with their pair factors (and ff's gradients), in the order of ``divergence_all``."""
        return (self.ff_start, self.ff_idx, self.ff_f, self.ff_g, self.fb_start, self.fb_idx, self.fb_f,
                self.bf_start, self.bf_idx, self.bf_f)

    @property
    def fluid_gradient_lists(self):
        """Fluid-fluid lists with their factors and stored gradients, then the fluid-boundary
        lists with their factors: the order of ``pressure_accel_walls`` and of the implicit
        viscosity's sweeps that read the gradients (``sph.viscous.divergence_and_shear_rate``,
        ``laplacian_local_scale_transpose``; ``transpose_stress_packed`` takes ff's alone)."""
        return (self.ff_start, self.ff_idx, self.ff_f, self.ff_g, self.fb_start, self.fb_idx, self.fb_f)

    @property
    def fluid_factor_lists(self):
        """Fluid-fluid and fluid-boundary lists with their pair factors."""
        return (self.ff_start, self.ff_idx, self.ff_f, self.fb_start, self.fb_idx, self.fb_f)

    @property
    def fluid_lists(self):
        return (self.ff_start, self.ff_idx, self.fb_start, self.fb_idx)
