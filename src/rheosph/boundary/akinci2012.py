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
from ..state import BoundaryState


def boundary_volumes(xb: np.ndarray, nbrs, h: float, W, period) -> np.ndarray:
    """V_b [m^3] from boundary-boundary neighbour lists ``nbrs`` (self included); ``W`` is a
    kernel id (``rheosph.kernels.kernel_id``)."""
    # the kernel sum with unit weights: one compiled sweep for both (a second one cost 2 s
    # of a fresh install's start-up)
    return 1.0 / wall_rest_density(xb, nbrs, h, W, period, np.ones(xb.shape[0]))


def wall_particles(xb: np.ndarray, nbrs, h: float, W, period, rho0: float, lattice, lattice_volume: float):
    """The boundary particles at ``xb`` (Nb, 3) [m] as a ``BoundaryState``: volume V_b [m^3]
    and "mass" psi_b = rho0 V_b [kg] for a fluid of rest density ``rho0`` [kg/m^3].

    V_b is Akinci's 1 / sum_k W_bk (``boundary_volumes``; ``nbrs``, ``h``, ``W``, ``period``
    as there) except where ``lattice`` (Nb,) bool is set: particles of walls that continue
    the fluid's lattice or rings (box and cylinder walls, with enough layers to fill the
    kernel support) get ``lattice_volume``, the fluid's lattice volume m / rho0. A fluid
    particle at a flat wall (or in a corner) then sees a complete lattice and starts at
    exactly rho0; 1 / sum W (kept for sampled meshes) over-weights thick walls (+4.6 % at a
    2-layer wall). The wall velocities are left at zero (static walls)."""
    vol = boundary_volumes(xb, nbrs, h, W, period)
    vol[np.asarray(lattice, dtype=bool)] = lattice_volume
    return BoundaryState(xb, vol, rho0 * vol)


@njit(**PARALLEL)
def _wall_density(xb, start, idx, h, W, period, psi, out):
    """out_b = sum_k psi_k W_bk over the lists (with psi = 1: the kernel sum)."""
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
