"""Z-order (Morton) sort of particles by their grid cell, for cache locality."""

import numpy as np
from numba import njit

from .._numba import DEVICE, SERIAL
from .grid import _cell_of


@njit(**DEVICE)
def _spread21(v):
    """Spread the low 21 bits of v so that two zero bits separate consecutive bits."""
    v &= 0x1FFFFF
    v = (v | (v << 32)) & 0x1F00000000FFFF
    v = (v | (v << 16)) & 0x1F0000FF0000FF
    v = (v | (v << 8)) & 0x100F00F00F00F00F
    v = (v | (v << 4)) & 0x10C30C30C30C30C3
    v = (v | (v << 2)) & 0x1249249249249249
    return v


@njit(**SERIAL)
def _morton_keys(x, lo, cell, dims):
    """Z-order key of each point's cell. Serial: it runs once per re-sort, and a parallel
    loop cost 1 s of a fresh install's start-up."""
    n = x.shape[0]
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx, cy, cz = _cell_of(x, i, lo, cell, dims)  # the clamped cell, as binning computes it
        key[i] = _spread21(cx) | (_spread21(cy) << 1) | (_spread21(cz) << 2)
    return key


def morton_order(x: np.ndarray, grid) -> np.ndarray:
    """Permutation (int64) that sorts points ``x`` [m] along the Z-order curve of ``grid``'s cells."""
    keys = _morton_keys(np.ascontiguousarray(x, dtype=np.float64), grid.lo, grid.cell, grid.dims)
    return np.argsort(keys, kind="stable")
