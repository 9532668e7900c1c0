"""The discretisation a step works on: positions, neighbour lists, kernel, masses."""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Discretisation:
    """Arrays and constants every SPH operator of one step needs.

    Attributes
    ----------
    x : (N,3) float64
        Fluid positions [m] at the start of the step.
    xb : (Nb,3) float64
        Boundary particle positions [m].
    ff_start, ff_idx : CSR fluid-fluid neighbour lists (self included).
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
    period : (3,) float64
        Periodic lengths [m], 0 on non-periodic axes.
    bf_start, bf_idx : CSR boundary-fluid lists (fluid neighbours of each boundary
        particle); empty arrays unless the pressure solver asked for them.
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

    @property
    def n(self) -> int:
        return self.x.shape[0]

    @property
    def fluid_lists(self):
        return (self.ff_start, self.ff_idx, self.fb_start, self.fb_idx)
