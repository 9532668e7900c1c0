"""Matrix-free, Jacobi-preconditioned conjugate gradients on (N, 3) arrays.

The solver knows nothing of the physics: the caller passes the operator (a function that
returns A p for a direction p), the right-hand side, the start, the diagonal of A (as a
function, asked for only when there is something to solve) and the scale of its stopping
rule. A must be symmetric positive definite under the plain dot product over all N x 3
entries (rheosph's implicit viscosity: A = I - dt L_mu, see ``rheosph.viscosity.implicit``).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ._numba import DEVICE, PARALLEL, SERIAL

__all__ = ["CGResult", "add_uniform", "combine", "conjugate_gradient", "dot", "residual"]


def _flat(a):
    """The (N, 3) array ``a`` as a flat view (the kernels below write through it)."""
    if not a.flags.c_contiguous:
        raise ValueError("conjugate_gradient works on C-contiguous (N, 3) arrays")
    return a.reshape(-1)


#: the flat vectors are cut into this many blocks, whatever the thread count: each block's
#: partial sums are added in block order, so a dot product does not change with the threads
BLOCKS = 64


@njit(**DEVICE)
def _block(n, t):
    """(first, end) of block t of ``BLOCKS`` over n entries."""
    return (n * t) // BLOCKS, (n * (t + 1)) // BLOCKS


# The vector kernels loop over flat views (a flat loop vectorises where the (i, c) double
# loop did not: a dot product over 13,671 x 3 entries took 7 us against 50 us, measured),
# in BLOCKS blocks run in parallel, the partial sums kept per block and added serially.

@njit(**PARALLEL)
def _residual(b, ax, r):
    part = np.empty(BLOCKS)  # every block writes its entry
    for t in prange(BLOCKS):
        lo, hi = _block(r.shape[0], t)
        acc = 0.0
        for k in range(lo, hi):
            rk = b[k] - ax[k]
            r[k] = rk
            acc += rk * rk
        part[t] = acc
    return _sum(part)


@njit(**SERIAL)
def _sum(part):
    total = 0.0
    for t in range(part.shape[0]):
        total += part[t]
    return total


def residual(b, x, ax, r):
    """r = b - A x, with ``ax`` = A x (all (N, 3), C-contiguous); returns r . r. ``x`` is not
    read: A x is given."""
    return _residual(_flat(b), _flat(ax), _flat(r))


def dot(a, b) -> float:
    """a . b over all entries of two C-contiguous (N, 3) arrays, the same on any thread count.
    In the step, use this, not NumPy's dot or vdot: those call BLAS, whose own threads then
    spin beside Numba's (measured: the paper's column took 60 ms a step on 2 threads instead
    of 11 with one np.vdot a step)."""
    return _dot(_flat(a), _flat(b))


@njit(**PARALLEL)
def _combine(out, a, beta, b, scale):
    for k in prange(out.shape[0]):
        out[k] = (a[k] + beta * b[k]) * scale


def combine(out, a, beta, b, scale=1.0):
    """out = (a + beta b) scale over all entries of C-contiguous (N, 3) arrays, in one
    parallel pass (``out`` may be ``a`` or ``b``): NumPy's ``out[:] = a; out += beta * b``
    makes three passes and a temporary, about 30 us each on 13,671 particles."""
    _combine(_flat(out), _flat(a), float(beta), _flat(b), float(scale))
    return out


@njit(**PARALLEL)
def _add_uniform(out, u0, u1, u2):
    for i in prange(out.shape[0]):
        out[i, 0] += u0
        out[i, 1] += u1
        out[i, 2] += u2


def add_uniform(out, u):
    """out += u for every row of the (N, 3) array ``out``, ``u`` (3,), in one parallel pass:
    NumPy's broadcast ``out += u`` runs its inner loop over the three entries of a row and
    took 58 us on 13,671 particles (measured), about 1 % of the paper's column's step."""
    _add_uniform(out, float(u[0]), float(u[1]), float(u[2]))
    return out


@njit(**PARALLEL)
def _precondition(r, diag, inv, p):
    """inv = 1 / diag, p = r inv; returns r . p."""
    part = np.empty(BLOCKS)  # every block writes its entry
    for t in prange(BLOCKS):
        lo, hi = _block(r.shape[0], t)
        acc = 0.0
        for k in range(lo, hi):
            d = 1.0 / diag[k]
            inv[k] = d
            z = r[k] * d
            p[k] = z
            acc += r[k] * z
        part[t] = acc
    return _sum(part)


@njit(**PARALLEL)
def _dot(p, ap):
    part = np.empty(BLOCKS)  # every block writes its entry
    for t in prange(BLOCKS):
        lo, hi = _block(p.shape[0], t)
        acc = 0.0
        for k in range(lo, hi):
            acc += p[k] * ap[k]
        part[t] = acc
    return _sum(part)


@njit(**PARALLEL)
def _advance(x, r, p, ap, inv, step):
    """x += step p, r -= step A p; returns (r . z, r . r) with z = r inv (inv = 1 / diag)."""
    part = np.empty((BLOCKS, 2))  # every block writes its entries
    for t in prange(BLOCKS):
        lo, hi = _block(x.shape[0], t)
        rz = 0.0
        rr = 0.0
        for k in range(lo, hi):
            x[k] += step * p[k]
            rk = r[k] - step * ap[k]
            r[k] = rk
            rz += rk * rk * inv[k]
            rr += rk * rk
        part[t, 0] = rz
        part[t, 1] = rr
    return _sum(part[:, 0]), _sum(part[:, 1])


@njit(**PARALLEL)
def _direction(p, r, inv, beta):
    """p = r inv + beta p."""
    for t in prange(BLOCKS):
        lo, hi = _block(p.shape[0], t)
        for k in range(lo, hi):
            p[k] = r[k] * inv[k] + beta * p[k]


@dataclass(frozen=True)
class CGResult:
    """``iterations`` made and the final ``relative`` residual |b - A x| / scale."""

    iterations: int
    relative: float


def conjugate_gradient(apply, b, x, diagonal, scale: float, tolerance: float, max_iterations: int, r, p,
                       rr=None) -> CGResult:
    """Solve A x = b for ``x`` (N, 3), in place, from the ``x`` given.

    Parameters
    ----------
    apply : callable
        ``apply(y) -> A y``, (N, 3); it may return the same buffer each call.
    b : (N, 3) float64
        Right-hand side.
    x : (N, 3) float64
        Start; the solution on return.
    diagonal : callable
        ``diagonal() -> diag(A)`` (N, 3), positive; called once, and only when the start's
        relative residual is above ``tolerance``.
    scale : float
        Stops when |b - A x| <= tolerance * scale (> 0), or after ``max_iterations``, or when a
        direction has no positive curvature.
    r, p : (N, 3) float64
        Work arrays; ``r`` holds the final residual on return.
    rr : float, optional
        r . r when ``r`` already holds b - A x of the start (saves an application of A).
    """
    if rr is None:
        rr = residual(b, x, apply(x), r)
    rel = math.sqrt(rr) / scale
    it = 0
    if rel <= tolerance:
        return CGResult(0, rel)
    xf, rf, pf = _flat(x), _flat(r), _flat(p)
    inv = np.empty_like(rf)  # 1 / diag(A): multiplications in the loop below, not divisions
    rz = _precondition(rf, _flat(diagonal()), inv, pf)
    while rel > tolerance and it < max_iterations:
        ap = _flat(apply(p))
        pap = _dot(pf, ap)
        if pap <= 0.0:
            break
        rz_new, rr = _advance(xf, rf, pf, ap, inv, rz / pap)
        _direction(pf, rf, inv, rz_new / rz)
        rz = rz_new
        it += 1
        rel = math.sqrt(rr) / scale
    return CGResult(it, rel)
