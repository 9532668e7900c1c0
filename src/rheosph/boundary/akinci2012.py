"""Boundary particles after Akinci et al. 2012.

N. Akinci, M. Ihmsen, G. Akinci, B. Solenthaler, M. Teschner, "Versatile rigid-fluid
coupling for incompressible SPH", ACM Trans. Graph. 31(4), 2012, doi:10.1145/2185520.2185558.

A boundary particle b gets the volume V_b = 1 / sum_k W(x_b - x_k) over the
boundary particles k (itself included), so that irregular or thin samplings
contribute the right amount of "mass" psi_b = rho0 V_b to the fluid density.
"""

import numpy as np
from numba import njit, prange

from .._numba import PARALLEL
from ..kernels import kernel_value
from ..sph import pair_vector


@njit(**PARALLEL)
def _volumes(xb, start, idx, h, W, period, out):
    for b in prange(xb.shape[0]):
        s = 0.0
        for q in range(start[b], start[b + 1]):
            k = idx[q]
            dx, dy, dz, r = pair_vector(xb, b, xb, k, period)
            s += kernel_value(W, r, h)
        out[b] = 1.0 / s


def boundary_volumes(xb: np.ndarray, nbrs, h: float, W, period) -> np.ndarray:
    """V_b [m^3] from boundary-boundary neighbour lists ``nbrs`` (self included); ``W`` is a
    kernel id (``rheosph.kernels.kernel_id``)."""
    out = np.empty(xb.shape[0])
    if xb.shape[0]:
        _volumes(xb, nbrs.start, nbrs.idx, h, W, np.asarray(period, dtype=np.float64), out)
    return out


@njit(**PARALLEL)
def _wall_density(xb, start, idx, h, W, period, psi, out):
    for b in prange(xb.shape[0]):
        s = 0.0
        for q in range(start[b], start[b + 1]):
            k = idx[q]
            dx, dy, dz, r = pair_vector(xb, b, xb, k, period)
            s += psi[k] * kernel_value(W, r, h)
        out[b] = s


def wall_rest_density(xb: np.ndarray, nbrs, h: float, W, period, psi) -> np.ndarray:
    """Wall-wall part of the wall particles' density, sum_k psi_k W_bk [kg/m^3]."""
    out = np.zeros(xb.shape[0])
    if xb.shape[0]:
        _wall_density(xb, nbrs.start, nbrs.idx, h, W, np.asarray(period, dtype=np.float64), psi, out)
    return out
