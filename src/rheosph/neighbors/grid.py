"""Uniform cell grid ("compact hashing" in a bounded domain) and CSR neighbour lists.

The domain box is divided into ``dims`` cells of edge ``cell >= h``; a point's
cell key is ``(cx * dims[1] + cy) * dims[2] + cz``. Binning is a counting sort
(O(N), serial: a histogram, a prefix sum, a scatter); the query is parallel over
the query points and visits the 27 cells around each one once, reading the sources
from a cell-sorted copy (the three cells of a z column are one contiguous run). Each
chunk of queries fills a fixed-width scratch block that is then packed into the CSR
arrays, so every candidate pair is tested once and no list is resized in place. When the
queries are the sources (a fluid's own neighbours) on a grid without periodic axes, each
query scans only the half of the stencil after its own slot and the lists are mirrored
(``_mirror``): every pair is tested once, not twice.

Periodic axes wrap both the cell stencil and the pair vector (minimum image):
along such an axis the domain length must hold at least 3 cells.

Points outside the domain are clamped into the border cells, so the search stays
correct for them (only slower); the simulator treats leaving the domain as a
failure anyway (``diagnostics``).
"""

from dataclasses import dataclass
import math

import numpy as np
import numba
from numba import njit, prange

from .._numba import CALLED, PARALLEL, SERIAL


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
        # ext / radius just below a whole number by round-off (6 spacings over a support of 2
        # gave 2.9999999999999996) counts as that number: the cells are then shorter than the
        # radius by round-off only, and a pair that far apart has W = 0
        dims = np.maximum(np.floor(ext / radius * (1.0 + 1e-12)).astype(np.int64), 1)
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

    def covering(self, x: np.ndarray) -> "Grid":
        """The block of this grid's cells (same cells, same alignment) that holds the points
        ``x`` (N,3) [m]; periodic axes are kept whole. A search among these points on it finds
        the same pairs, and binning them costs O(block cells), not O(domain cells): the
        paper's 6 m box has 476,100 cells of h, a splashing column of 13,671 particles a few
        thousand. Points outside the domain are clamped
        into the border cells, as on the whole grid."""
        if x.shape[0] == 0:
            return self
        xmin, xmax = _bounds(np.ascontiguousarray(x, dtype=np.float64))
        first = np.clip(np.floor((xmin - self.lo) / self.cell), 0, self.dims - 1).astype(np.int64)
        last = np.clip(np.floor((xmax - self.lo) / self.cell), first, self.dims - 1).astype(np.int64)
        periodic = self.period > 0.0
        first[periodic] = 0
        last[periodic] = self.dims[periodic] - 1
        if not first.any() and np.array_equal(last, self.dims - 1):  # the whole grid
            return self
        lo = self.lo + first * self.cell
        hi = np.where(last == self.dims - 1, self.hi, self.lo + (last + 1) * self.cell)
        return Grid(lo, hi, self.cell.copy(), last - first + 1, self.period.copy())


@dataclass(frozen=True)
class CellIndex:
    """Points sorted by cell: the points of cell c are ``order[start[c]:start[c+1]]``;
    ``points`` holds their positions in that order (the query reads the sources from it, so
    static points, binned once, are not copied again per query)."""

    start: np.ndarray  # (ncells+1,) int64
    order: np.ndarray  # (N,) int64
    points: np.ndarray  # (N,3) float64 [m], points[k] = x[order[k]]


@dataclass(frozen=True)
class NeighborList:
    """CSR neighbour lists: neighbours of query i are ``idx[start[i]:start[i+1]]``."""

    start: np.ndarray  # (N+1,) int64
    idx: np.ndarray  # (M,) int32


def any_point_near(cells: CellIndex, grid: Grid, x: np.ndarray) -> bool:
    """Whether a point binned in ``cells`` (on ``grid``, cells of at least the search radius)
    may lie within one cell edge of a point of ``x`` (N,3) [m]: one of them is in the cells
    of the bounding box of ``x`` widened by one cell each way. False means a query of ``x``
    against those points finds nothing. True whatever the points where an axis is periodic
    or ``x`` holds a NaN or an infinity (the query then decides)."""
    if cells.order.shape[0] == 0 or x.shape[0] == 0:
        return False
    if grid.period.max() > 0.0:
        return True
    xmin, xmax = _bounds(x)
    return _any_in_box(cells.start, grid.lo, grid.cell, grid.dims, xmin, xmax)


@njit(**SERIAL)
def _any_in_box(start, lo, cell, dims, xmin, xmax):
    """``any_point_near``'s test (one call, not a dozen NumPy ones: it runs every step):
    whether a cell of the box [xmin, xmax] (3,) [m] widened by one cell (edges ``cell`` (3,)
    [m]) holds a point; True when a bound is not finite."""
    first = np.empty(3, dtype=np.int64)
    last = np.empty(3, dtype=np.int64)
    for a in range(3):
        if not (math.isfinite(xmin[a]) and math.isfinite(xmax[a])):
            return True
        # clamped as floats first (np.floor: math.floor gives an int64 in Numba): a far
        # point's cell index would overflow an integer
        first[a] = int(min(max(np.floor((xmin[a] - lo[a]) / cell[a]) - 1.0, 0.0), dims[a] - 1.0))
        last[a] = int(min(max(np.floor((xmax[a] - lo[a]) / cell[a]) + 1.0, 0.0), dims[a] - 1.0))
    for cx in range(first[0], last[0] + 1):
        for cy in range(first[1], last[1] + 1):
            column = (cx * dims[1] + cy) * dims[2]
            if start[column + last[2] + 1] > start[column + first[2]]:
                return True
    return False


@njit(**SERIAL)
def _bounds(x):
    """Per-axis minimum and maximum of the points (N,3), N >= 1. Serial: as a parallel loop it
    compiled in 1.7-2.0 s against 0.5 s (a fresh install's start-up), for a pass made once per
    rebuild of the lists."""
    lo0 = x[0, 0]
    lo1 = x[0, 1]
    lo2 = x[0, 2]
    hi0 = lo0
    hi1 = lo1
    hi2 = lo2
    for i in range(x.shape[0]):
        lo0 = min(lo0, x[i, 0])
        lo1 = min(lo1, x[i, 1])
        lo2 = min(lo2, x[i, 2])
        hi0 = max(hi0, x[i, 0])
        hi1 = max(hi1, x[i, 1])
        hi2 = max(hi2, x[i, 2])
    return np.array([lo0, lo1, lo2]), np.array([hi0, hi1, hi2])


@njit(**CALLED)
def _cell_coord(xa, lo, cell, dim):
    """Cell coordinate of ``xa`` along one axis, clamped into [0, dim - 1]: NaN to 0, +inf to
    dim - 1. The float is clamped before it becomes an integer: ``math.floor`` returns one,
    and the conversion is undefined in compiled code for NaN, +-inf and values beyond int64
    (x86 gives INT64_MIN, so +inf landed in cell 0) and raises in Python
    (NUMBA_DISABLE_JIT=1); ``np.floor`` stays a float. ``not q >= 0`` holds for NaN
    (FASTMATH leaves nnan out)."""
    q = np.floor((xa - lo) / cell)
    if not q >= 0.0:
        return 0
    if q >= dim:
        return dim - 1
    return int(q)


@njit(**CALLED)
def _cell_of(x, i, lo, cell, dims):
    """Cell coordinates (cx, cy, cz) of point i of x, clamped into the grid."""
    return (_cell_coord(x[i, 0], lo[0], cell[0], dims[0]), _cell_coord(x[i, 1], lo[1], cell[1], dims[1]),
            _cell_coord(x[i, 2], lo[2], cell[2], dims[2]))


@njit(**SERIAL)
def _counting_sort(x, lo, cell, dims):
    n = x.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    key = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx, cy, cz = _cell_of(x, i, lo, cell, dims)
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


@njit(**PARALLEL)
def _gather_rows(x, order):
    out = np.empty((order.shape[0], 3))
    for s in prange(order.shape[0]):
        j = order[s]
        out[s, 0] = x[j, 0]
        out[s, 1] = x[j, 1]
        out[s, 2] = x[j, 2]
    return out


def bin_points(x: np.ndarray, grid: Grid) -> CellIndex:
    """Counting-sort the points ``x`` (N,3) [m] into the cells of ``grid``."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    start, order = _counting_sort(x, grid.lo, grid.cell, grid.dims)
    return CellIndex(start, order, _gather_rows(x, order))


@njit(**CALLED)
def _wrap_cell(c, dim, periodic):
    """Cell coordinate along one axis after wrapping; -1 if outside a bounded axis."""
    if c < 0:
        return c + dim if periodic else -1
    if c >= dim:
        return c - dim if periodic else -1
    return c


@njit(**CALLED)
def _scan(i, xq, xs_sorted, start, lo, cell, dims, period, r2max, out, pos, cap):
    """Visit the 27 cells around query i; count its neighbours and write the first ``cap``
    of them to ``out[pos:]`` as slots of the cell-sorted sources (the cell order maps them
    to source indices; the slots after them, up to ``cap``, may be overwritten). Returns the
    count (which may exceed ``cap``). Writing the slot, not the source index, takes a load
    off every candidate: only the neighbours are mapped, when the rows are packed. The
    query's own slot, where it is a source too, is left out when the rows are packed, not
    here: a test per candidate is dearer (docs/performance.md).

    The three cells along z of one (x, y) column are adjacent in key order, so their
    points are one contiguous run of the cell-sorted sources ``xs_sorted`` (except where
    a periodic z axis wraps: then cell by cell)."""
    cx, cy, cz = _cell_of(xq, i, lo, cell, dims)
    qx = xq[i, 0]
    qy = xq[i, 1]
    qz = xq[i, 2]
    px = period[0] > 0.0
    py = period[1] > 0.0
    pz = period[2] > 0.0
    wrap_z = pz and (cz == 0 or cz == dims[2] - 1)
    nruns = 3 if wrap_z else 1
    cnt = 0
    for ox in range(-1, 2):
        ax = _wrap_cell(cx + ox, dims[0], px)
        if ax < 0:
            continue
        for oy in range(-1, 2):
            ay = _wrap_cell(cy + oy, dims[1], py)
            if ay < 0:
                continue
            column = (ax * dims[1] + ay) * dims[2]
            for run in range(nruns):
                if wrap_z:
                    z0 = _wrap_cell(cz - 1 + run, dims[2], pz)  # pz, not True: no literal specialisation
                    s0 = start[column + z0]
                    s1 = start[column + z0 + 1]
                else:
                    s0 = start[column + max(cz - 1, 0)]
                    s1 = start[column + min(cz + 1, dims[2] - 1) + 1]
                for s in range(np.uint64(s0), np.uint64(s1)):  # unsigned: no negative-index wrap code
                    dx = qx - xs_sorted[s, 0]
                    dy = qy - xs_sorted[s, 1]
                    dz = qz - xs_sorted[s, 2]
                    if px:
                        dx -= period[0] * math.floor(dx / period[0] + 0.5)
                    if py:
                        dy -= period[1] * math.floor(dy / period[1] + 0.5)
                    if pz:
                        dz -= period[2] * math.floor(dz / period[2] + 0.5)
                    # branch-free: every candidate is written to the next free slot and
                    # counted only if it is a neighbour (the distance test is mispredicted
                    # too often to branch on; measured 14-18 % faster at 110k particles)
                    if cnt < cap:
                        out[pos + cnt] = s
                    cnt += (dx * dx + dy * dy + dz * dz < r2max)
    return cnt


@njit(**CALLED)
def _scan_run(qx, qy, qz, xs_sorted, s0, s1, r2max, out, pos, cnt, cap):
    """The candidate loop over the cell-sorted slots [s0, s1) for the query at (qx, qy, qz):
    writes every candidate to the next free slot of ``out[pos:pos + cap]`` and advances
    ``cnt`` for a neighbour only (branch-free: the distance test is mispredicted too often
    to branch on; 14-18 % faster at 110k particles, measured). Returns the new count.
    ``_scan`` has the periodic twin of this loop, with the minimum image per candidate."""
    for s in range(np.uint64(s0), np.uint64(s1)):  # unsigned: no negative-index wrap code
        dx = qx - xs_sorted[s, 0]
        dy = qy - xs_sorted[s, 1]
        dz = qz - xs_sorted[s, 2]
        if cnt < cap:
            out[pos + cnt] = s
        cnt += (dx * dx + dy * dy + dz * dz < r2max)
    return cnt


@njit(**CALLED)
def _scan_bounded(i, xq, xs_sorted, start, lo, cell, dims, r2max, out, pos, cap):
    """``_scan`` for a grid without periodic axes: the 3 x 3 columns around the query's cell
    clipped to the grid, each one run of 3 cells; no wrap tests in the candidate loop
    (14-27 % faster at 110k particles)."""
    cx, cy, cz = _cell_of(xq, i, lo, cell, dims)
    z0 = max(cz - 1, 0)
    z1 = min(cz + 1, dims[2] - 1) + 1
    cnt = np.int64(0)  # not a literal 0: one specialisation of _scan_run
    for ax in range(max(cx - 1, 0), min(cx + 1, dims[0] - 1) + 1):
        for ay in range(max(cy - 1, 0), min(cy + 1, dims[1] - 1) + 1):
            column = (ax * dims[1] + ay) * dims[2]
            cnt = _scan_run(xq[i, 0], xq[i, 1], xq[i, 2], xs_sorted, start[column + z0], start[column + z1], r2max,
                            out, pos, cnt, cap)
    return cnt


@njit(**CALLED)
def _scan_forward(i, own, xq, xs_sorted, start, dims, r2max, out, pos, cap):
    """Half of ``_scan_bounded`` for a query that is source ``order[own] = i`` itself: the
    slots after its own in its column's run, and the runs of the columns after its own in
    key order, (cx, cy + 1) and (cx + 1, cy - 1 .. cy + 1). Every pair of points is found
    by exactly one of the two, so the candidates are halved; ``_mirror`` completes the lists.

    The query's cell is the one it was binned in, found from its slot: recomputed from its
    position it can differ by one for a point on a cell face (the division may be compiled
    as a multiplication by the reciprocal in one kernel and not in the other; on the 1M
    dam break's lattice 90,000 points lie on faces), and the half stencil of a neighbouring
    cell finds some pairs twice."""
    key = np.searchsorted(start, own, side="right") - 1  # start[key] <= own < start[key + 1]
    cz = key % dims[2]
    cy = (key // dims[2]) % dims[1]
    cx = key // (dims[1] * dims[2])
    qx = xq[i, 0]
    qy = xq[i, 1]
    qz = xq[i, 2]
    z0 = max(cz - 1, 0)
    z1 = min(cz + 1, dims[2] - 1) + 1
    column = (cx * dims[1] + cy) * dims[2]
    cnt = _scan_run(qx, qy, qz, xs_sorted, own + 1, start[column + z1], r2max, out, pos, np.int64(0), cap)
    if cy + 1 < dims[1]:
        column = (cx * dims[1] + cy + 1) * dims[2]
        cnt = _scan_run(qx, qy, qz, xs_sorted, start[column + z0], start[column + z1], r2max, out, pos, cnt, cap)
    if cx + 1 < dims[0]:
        for ay in range(max(cy - 1, 0), min(cy + 1, dims[1] - 1) + 1):
            column = ((cx + 1) * dims[1] + ay) * dims[2]
            cnt = _scan_run(qx, qy, qz, xs_sorted, start[column + z0], start[column + z1], r2max, out, pos, cnt, cap)
    return cnt


@njit(**CALLED)
def _scan_row(i, own, forward, xq, xs_sorted, start, lo, cell, dims, period, r2max, out, pos, cap):
    """``_scan_forward`` for a half search, else ``_scan_bounded`` on a grid without periodic
    axes (``period`` None) and ``_scan`` on one with. The test of ``period`` is decided when
    the function compiles (Numba prunes the branch of a None argument), so a grid without
    periodic axes never compiles ``_scan`` (2 s of a fresh install's start-up)."""
    if forward:
        return _scan_forward(i, own, xq, xs_sorted, start, dims, r2max, out, pos, cap)
    if period is None:
        return _scan_bounded(i, xq, xs_sorted, start, lo, cell, dims, r2max, out, pos, cap)
    return _scan(i, xq, xs_sorted, start, lo, cell, dims, period, r2max, out, pos, cap)


@njit(**PARALLEL)
def _query(xq, xs_sorted, start, order, lo, cell, dims, period, radius, exclude_self, forward, capacity, width,
           chunk):
    """One distance test per candidate pair: queries are scanned a chunk at a time into a
    (chunk, width) scratch block, which is then packed into the CSR array (mapping sorted
    slots to source indices); a query with more than ``width`` neighbours is rescanned into
    a row of its own first. ``capacity`` is a first guess of the number of pairs (the array
    grows if it is short). ``xs_sorted``: the sources in cell order (``CellIndex.points``).

    ``exclude_self``: query i is source i. The full scan finds it in its own slot of the
    cell order (distance 0, unless a coordinate is NaN: the same test decides), and the
    packing leaves that slot out. ``forward`` (with ``exclude_self``, on a grid without
    periodic axes): the half search of ``_scan_forward``, each pair in one of its two rows."""
    n = xq.shape[0]
    r2max = radius * radius
    nbr_start = np.empty(n + 1, dtype=np.int64)
    nbr_start[0] = 0
    idx = np.empty(max(capacity, 1), dtype=np.int32)
    scratch = np.empty(min(chunk, max(n, 1)) * width, dtype=np.int32)
    found = np.empty(min(chunk, max(n, 1)), dtype=np.int64)  # neighbours found by the scan
    counts = np.empty(min(chunk, max(n, 1)), dtype=np.int64)  # ... and listed
    own = np.full(n if exclude_self else 0, -1, dtype=np.int64)  # the query's own slot
    if exclude_self:
        for s in range(order.shape[0]):  # serial: O(N) loads; a prange here cost 1 s of compiling
            j = order[s]
            dx = xq[j, 0] - xs_sorted[s, 0]
            dy = xq[j, 1] - xs_sorted[s, 1]
            dz = xq[j, 2] - xs_sorted[s, 2]
            if forward or dx * dx + dy * dy + dz * dz < r2max:  # the full scan's test: found, so left out
                own[j] = s
    skip_own = exclude_self and not forward  # the full scan lists the query's own slot
    for c0 in range(0, n, chunk):
        m = min(chunk, n - c0)
        for t in prange(m):
            i = c0 + t
            o = own[i] if exclude_self else -1
            found[t] = _scan_row(i, o, forward, xq, xs_sorted, start, lo, cell, dims, period, r2max, scratch,
                                 t * width, width)
            counts[t] = found[t] - (skip_own and o >= 0)
        for t in range(m):
            nbr_start[c0 + t + 1] = nbr_start[c0 + t] + counts[t]
        total = nbr_start[c0 + m]
        if total > idx.shape[0]:
            grown = np.empty(max(total + total // 4, (n * total) // (c0 + m) + 1), dtype=np.int32)
            grown[:nbr_start[c0]] = idx[:nbr_start[c0]]
            idx = grown
        for t in prange(m):
            i = c0 + t
            k = found[t]
            p = nbr_start[i]
            o = own[i] if exclude_self else -1
            skip = o if skip_own else -1
            if k <= width:
                row = scratch[t * width:t * width + k]
            else:
                row = np.empty(k, dtype=np.int32)
                _scan_row(i, o, forward, xq, xs_sorted, start, lo, cell, dims, period, r2max, row,
                          np.int64(0), k)
            for q in range(k):
                sl = row[q]
                if sl != skip:  # false once a row at most: predicted
                    idx[p] = order[sl]
                    p += 1
    return nbr_start, idx


@njit(**PARALLEL)
def _mirror(start, idx, nchunks):
    """Symmetric lists from half lists (each pair in one of its two rows): row i gets its own
    entries, then every k whose row lists i, in order of k. The rows are cut into
    ``nchunks`` blocks; each block counts the entries it gives every row (a histogram of its
    own), so the scatter runs in parallel, each block into slots of its own, and the
    result depends on ``nchunks`` only, not on how the blocks are scheduled."""
    n = start.shape[0] - 1
    bounds = np.empty(nchunks + 1, dtype=np.int64)
    for t in range(nchunks + 1):
        bounds[t] = (n * t) // nchunks
    given = np.zeros((nchunks, n), dtype=np.int32)
    for t in prange(nchunks):
        for s in range(start[bounds[t]], start[bounds[t + 1]]):
            given[t, idx[s]] += 1
    full = np.empty(n + 1, dtype=np.int64)
    full[0] = 0
    for i in range(n):
        c = start[i + 1] - start[i]
        for t in range(nchunks):
            c += given[t, i]
        full[i + 1] = full[i] + c
    for j in prange(n):  # counts -> each block's first slot in row j
        o = full[j] + start[j + 1] - start[j]
        for t in range(nchunks):
            c = given[t, j]
            given[t, j] = o
            o += c
    out = np.empty(full[n], dtype=np.int32)
    for t in prange(nchunks):
        for i in range(bounds[t], bounds[t + 1]):
            p = full[i]
            for s in range(start[i], start[i + 1]):
                j = idx[s]
                out[p] = j
                p += 1
                out[given[t, j]] = i
                given[t, j] += 1
    return full, out


#: scratch row width of the query (neighbours per query held before packing); the cubic
#: spline at h = 2 dx has about 33 neighbours in a full lattice neighbourhood
_WIDTH = 64
#: queries scanned per parallel pass (scratch of _CHUNK x _WIDTH int32: 8 MB)
_CHUNK = 32768


def query(xq: np.ndarray, xs: np.ndarray, cells: CellIndex, grid: Grid, radius: float,
          exclude_self: bool = False, capacity: int = 0) -> NeighborList:
    """Neighbours within ``radius`` [m] (strictly closer) of each query point.

    Parameters
    ----------
    xq : (N,3) float64
        Query points [m].
    xs : (M,3) float64
        Source points [m], binned in ``cells`` on ``grid`` (the search reads their
        positions at binning time, ``cells.points``).
    exclude_self : bool
        Skip j == i (only meaningful when ``xq is xs``).
    capacity : int
        Expected number of pairs (e.g. the last step's count plus a margin); 0 guesses
        from the number of queries. A short guess costs a copy, not a wrong result.

    Returns
    -------
    NeighborList
        Within one query's list, sources come in cell order (not sorted by index); with
        ``exclude_self`` on a grid without periodic axes, first those that the half search
        found from this query, in cell order, then those that found it, by index (the same
        on every run with the same number of Numba threads).
    """
    if radius > float(np.min(grid.cell)) * (1 + 1e-12):
        raise ValueError(f"search radius {radius} exceeds the grid cell {np.min(grid.cell)}")
    if capacity <= 0:
        capacity = 40 * xq.shape[0]
    if cells.order.shape[0] != xs.shape[0]:
        raise ValueError(f"cells hold {cells.order.shape[0]} points, the sources {xs.shape[0]}")
    # the queries are the sources on a grid without periodic axes: search half the pairs
    # (each in one of its two rows) and mirror them; wrapped stencils keep the full search
    periodic = bool(np.any(grid.period > 0.0))
    forward = exclude_self and not periodic
    start, buf = _query(xq, cells.points, cells.start, cells.order, grid.lo, grid.cell, grid.dims,
                        grid.period if periodic else None, float(radius), exclude_self, forward,
                        int(capacity) // 2 + 1024 if forward else int(capacity), _WIDTH, _CHUNK)
    total = int(start[-1])
    if forward:
        # blocks by the size of the thread pool, not by the threads of this step: the lists do
        # not change when rheosph.threads changes the count between steps
        return NeighborList(*_mirror(start, buf[:total], max(int(numba.config.NUMBA_NUM_THREADS), 1)))
    idx = buf[:total]
    if buf.shape[0] > 1.25 * total + 1024:
        idx = idx.copy()  # a generous guess: do not keep its unused tail
    return NeighborList(start, idx)


@njit(**SERIAL)
def _mark_active(idx, local):
    """The distinct sources of ``idx``, in order of first occurrence; each one's ``local``
    entry set from -1 to 0 (``local``: (n_sources,) all -1 on entry)."""
    m = idx.shape[0]
    seen = np.empty(m, dtype=np.int64)
    n_act = 0
    for s in range(m):
        b = idx[s]
        if local[b] < 0:
            local[b] = 0
            seen[n_act] = b
            n_act += 1
    return seen[:n_act]


@njit(**SERIAL)
def _transpose_active(start, idx, local, active):
    """The transpose of the lists over the sorted ``active`` sources of ``_mark_active``;
    ``local`` is all -1 again on return (so a caller can keep it: the work is O(pairs + K),
    nothing per source)."""
    n = start.shape[0] - 1
    m = idx.shape[0]
    n_act = active.shape[0]
    for k in range(n_act):
        local[active[k]] = k
    t_start = np.zeros(n_act + 1, dtype=np.int64)
    for s in range(m):
        t_start[local[idx[s]] + 1] += 1
    for k in range(n_act):
        t_start[k + 1] += t_start[k]
    fill = t_start[:-1].copy()
    t_idx = np.empty(m, dtype=np.int32)
    local_idx = np.empty(m, dtype=np.int32)
    for i in range(n):
        for s in range(start[i], start[i + 1]):
            k = local[idx[s]]
            local_idx[s] = k
            t_idx[fill[k]] = i
            fill[k] += 1
    for k in range(n_act):
        local[active[k]] = -1
    return local_idx, t_start, t_idx


def active_transpose(lists: NeighborList, n_sources: int, work: np.ndarray = None):
    """Restrict neighbour lists to the sources that occur in them, and transpose.

    Parameters
    ----------
    lists : NeighborList
        Neighbours (among ``n_sources`` source points) of each query point.
    work : (n_sources,) int64 array of -1, optional
        Scratch that a caller calling again and again keeps (it is -1 again on return), so
        that a call costs nothing per source; allocated when omitted.

    Returns
    -------
    active : (K,) int64
        The sources that are some query's neighbour, ascending.
    local : NeighborList
        ``lists`` with every source index replaced by its position in ``active``.
    transposed : NeighborList
        For each active source, the queries that list it, ascending: the source-to-query
        lists, equal as sets to a search from the active sources.

    O(pairs) passes; used so that static wall particles away from the fluid cost nothing
    per step (the wall-to-fluid lists come from the fluid-to-wall ones).
    """
    if work is None:
        work = np.full(int(n_sources), -1, dtype=np.int64)
    elif work.shape[0] != n_sources:
        raise ValueError(f"work has {work.shape[0]} entries for {n_sources} sources")
    # the sort in NumPy, between two compiled passes: Numba's own sort took 2.3 of the 3.0 s
    # that compiling this function took in one piece (docs/performance.md, "Start-up")
    active = np.sort(_mark_active(lists.idx, work))
    local_idx, t_start, t_idx = _transpose_active(lists.start, lists.idx, work, active)
    return active, NeighborList(lists.start, local_idx), NeighborList(t_start, t_idx)


@njit(**SERIAL)
def _max_relative_displacements(x, a, b):
    """Largest |(x_i - ref_i) - mean displacement| [m] against the references ``a`` and ``b``,
    in one pass over ``x``. Serial, so that the means (and with them the decision to rebuild
    the lists) do not depend on the thread count (``rheosph.threads``)."""
    n = x.shape[0]
    s = np.zeros(6)
    for i in range(n):
        for c in range(3):
            s[c] += x[i, c] - a[i, c]
            s[3 + c] += x[i, c] - b[i, c]
    s /= max(n, 1)
    wa = 0.0
    wb = 0.0
    for i in range(n):
        da = 0.0
        db = 0.0
        for c in range(3):
            e = x[i, c] - a[i, c] - s[c]
            da += e * e
            e = x[i, c] - b[i, c] - s[3 + c]
            db += e * e
        wa = max(wa, da)
        wb = max(wb, db)
    return math.sqrt(wa), math.sqrt(wb)


def max_relative_displacements(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple:
    """``(max_relative_displacement(x, a), max_relative_displacement(x, b))`` [m] in one pass
    over ``x`` (the Verlet test and the lists' expected lifetime of each step)."""
    da, db = _max_relative_displacements(x, a, b)
    return float(da), float(db)


def max_relative_displacement(x: np.ndarray, x_ref: np.ndarray) -> float:
    """max_k |(x_k - x_ref_k) - c| [m] with c the mean displacement.

    Any two points have moved relative to each other by at most twice this much
    (|d_i - d_j| <= |d_i - c| + |d_j - c|), whatever their common motion: the test for
    keeping Verlet lists of a fluid in free fall, which moves a lot but not apart.
    """
    return max_relative_displacements(x, x_ref, x_ref)[0]
