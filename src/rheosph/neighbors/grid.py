"""Uniform cell grid ("compact hashing" in a bounded domain) and CSR neighbour lists.

The domain box is divided into ``dims`` cells of edge ``cell >= h``; a point's
cell key is ``(cx * dims[1] + cy) * dims[2] + cz``. Binning is a counting sort
(O(N), serial: a histogram, a prefix sum, a scatter); the query is parallel over
the query points and visits the 27 cells around each one, twice: once to count,
once to fill the CSR arrays, so no list is ever resized.

Periodic axes wrap both the cell stencil and the pair vector (minimum image):
along such an axis the domain length must hold at least 3 cells.

Points outside the domain are clamped into the border cells, so the search stays
correct for them (only slower); the simulator treats leaving the domain as a
failure anyway (``diagnostics``).
"""

from dataclasses import dataclass
import math

import numpy as np
from numba import njit, prange

from .._numba import DEVICE, PARALLEL, SERIAL


@dataclass(frozen=True)
class Grid:
    """Cell grid over the box [lo, hi).

    Attributes
    ----------
    lo, hi : (3,) float64 arrays
        Domain corners [m].
    cell : (3,) float64 array
        Cell edge per axis [m], >= the search radius.
    dims : (3,) int64 array
        Cells per axis.
    period : (3,) float64 array
        Domain length [m] along periodic axes, 0 along the others.
    """

    lo: np.ndarray
    hi: np.ndarray
    cell: np.ndarray
    dims: np.ndarray
    period: np.ndarray

    @classmethod
    def build(cls, lo, hi, radius, periodic=(False, False, False)):
        """Grid over [lo, hi] for search radius ``radius`` [m]."""
        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        ext = hi - lo
        if np.any(ext <= 0):
            raise ValueError(f"empty domain: lo={lo}, hi={hi}")
        dims = np.maximum(np.floor(ext / radius).astype(np.int64), 1)
        cell = ext / dims
        period = np.zeros(3)
        for a in range(3):
            if periodic[a]:
                if dims[a] < 3:
                    raise ValueError(
                        f"periodic axis {'xyz'[a]}: domain length {ext[a]:.6g} m holds fewer than "
                        f"3 search radii ({radius:.6g} m); make it at least {3 * radius:.6g} m"
                    )
                period[a] = ext[a]
        ncell = int(np.prod(dims))
        if ncell > 2**31 - 2:
            raise ValueError(f"grid of {ncell} cells is too large; shrink the domain")
        return cls(lo, hi, cell, dims, period)

    @property
    def ncells(self) -> int:
        return int(np.prod(self.dims))


@dataclass(frozen=True)
class CellIndex:
    """Points sorted by cell: the points of cell c are ``order[start[c]:start[c+1]]``."""

    start: np.ndarray  # (ncells+1,) int64
    order: np.ndarray  # (N,) int64


@dataclass(frozen=True)
class NeighborList:
    """CSR neighbour lists: neighbours of query i are ``idx[start[i]:start[i+1]]``."""

    start: np.ndarray  # (N+1,) int64
    idx: np.ndarray  # (M,) int32

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.start)


@njit(**DEVICE)
def _cell_coord(xa, lo, cell, dim):
    c = int(math.floor((xa - lo) / cell))
    if c < 0:
        return 0
    if c >= dim:
        return dim - 1
    return c


@njit(**SERIAL)
def _counting_sort(x, lo, cell, dims):
    n = x.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    key = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = _cell_coord(x[i, 0], lo[0], cell[0], dims[0])
        cy = _cell_coord(x[i, 1], lo[1], cell[1], dims[1])
        cz = _cell_coord(x[i, 2], lo[2], cell[2], dims[2])
        k = (cx * dims[1] + cy) * dims[2] + cz
        key[i] = k
        count[k + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        k = key[i]
        order[fill[k]] = i
        fill[k] += 1
    return count, order


def bin_points(x: np.ndarray, grid: Grid) -> CellIndex:
    """Counting-sort the points ``x`` (N,3) [m] into the cells of ``grid``."""
    start, order = _counting_sort(np.ascontiguousarray(x, dtype=np.float64), grid.lo, grid.cell, grid.dims)
    return CellIndex(start, order)


@njit(**DEVICE)
def _wrap_cell(c, dim, periodic):
    """Cell coordinate along one axis after wrapping; -1 if outside a bounded axis."""
    if c < 0:
        return c + dim if periodic else -1
    if c >= dim:
        return c - dim if periodic else -1
    return c


@njit(**DEVICE)
def _scan(i, xq, xs, start, order, lo, cell, dims, period, r2max, exclude_self, out, pos):
    """Visit the 27 cells around query i; count neighbours, and write them to
    ``out[pos:]`` when ``pos >= 0``. Returns the count."""
    cx = _cell_coord(xq[i, 0], lo[0], cell[0], dims[0])
    cy = _cell_coord(xq[i, 1], lo[1], cell[1], dims[1])
    cz = _cell_coord(xq[i, 2], lo[2], cell[2], dims[2])
    cnt = 0
    for ox in range(-1, 2):
        ax = _wrap_cell(cx + ox, dims[0], period[0] > 0.0)
        if ax < 0:
            continue
        for oy in range(-1, 2):
            ay = _wrap_cell(cy + oy, dims[1], period[1] > 0.0)
            if ay < 0:
                continue
            for oz in range(-1, 2):
                az = _wrap_cell(cz + oz, dims[2], period[2] > 0.0)
                if az < 0:
                    continue
                c = (ax * dims[1] + ay) * dims[2] + az
                for s in range(start[c], start[c + 1]):
                    j = order[s]
                    if exclude_self and j == i:
                        continue
                    r2 = 0.0
                    for a in range(3):
                        d = xq[i, a] - xs[j, a]
                        if period[a] > 0.0:
                            d -= period[a] * math.floor(d / period[a] + 0.5)
                        r2 += d * d
                    if r2 < r2max:
                        if pos >= 0:
                            out[pos + cnt] = j
                        cnt += 1
    return cnt


@njit(**PARALLEL)
def _query(xq, xs, start, order, lo, cell, dims, period, radius, exclude_self):
    n = xq.shape[0]
    r2max = radius * radius
    dummy = np.empty(0, dtype=np.int32)
    counts = np.empty(n + 1, dtype=np.int64)
    counts[0] = 0
    for i in prange(n):
        counts[i + 1] = _scan(i, xq, xs, start, order, lo, cell, dims, period, r2max, exclude_self, dummy, -1)
    nbr_start = np.cumsum(counts)
    idx = np.empty(nbr_start[n], dtype=np.int32)
    for i in prange(n):
        _scan(i, xq, xs, start, order, lo, cell, dims, period, r2max, exclude_self, idx, nbr_start[i])
    return nbr_start, idx


def query(xq: np.ndarray, xs: np.ndarray, cells: CellIndex, grid: Grid, radius: float,
          exclude_self: bool = False) -> NeighborList:
    """Neighbours within ``radius`` [m] (strictly closer) of each query point.

    Parameters
    ----------
    xq : (N,3) float64
        Query points [m].
    xs : (M,3) float64
        Source points [m], binned in ``cells`` on ``grid``.
    exclude_self : bool
        Skip j == i (only meaningful when ``xq is xs``).

    Returns
    -------
    NeighborList
        Within one query's list, sources come in cell order (not sorted by index).
    """
    if radius > float(np.min(grid.cell)) * (1 + 1e-12):
        raise ValueError(f"search radius {radius} exceeds the grid cell {np.min(grid.cell)}")
    start, idx = _query(xq, xs, cells.start, cells.order, grid.lo, grid.cell, grid.dims,
                        grid.period, float(radius), exclude_self)
    return NeighborList(start, idx)
