"""Matrix-free, Jacobi-preconditioned conjugate gradients on (N, 3) arrays.

The solver knows nothing of the physics: the caller passes the operator (a function that
returns A p for a direction p), the right-hand side, the start, the diagonal of A (as a
function, asked for only when there is something to solve) and the scale of its stopping
rule. A must be symmetric positive definite under the plain dot product over all N x 3
entries (rheosph's implicit viscosity: A = I - dt L_mu, see ``rheosph.viscosity.implicit``).
"""

import math
from dataclasses import dataclass

from numba import njit

from ._numba import SERIAL

__all__ = ["CGResult", "conjugate_gradient", "residual"]


def _flat(a):
    """The (N, 3) array ``a`` as a flat view (the kernels below write through it)."""
    if not a.flags.c_contiguous:
        raise ValueError("conjugate_gradient works on C-contiguous (N, 3) arrays")
    return a.reshape(-1)


# The vector kernels are serial loops over flat views: they move a few bytes per entry,
# so a second core adds little, and waking the second thread for a parallel loop cost more
# than the loop itself (about 0.1 ms with OMP_WAIT_POLICY=PASSIVE against 7-15 us for a
# serial pass over 13,671 x 3 entries, measured); the flat loop also vectorises where the
# (i, c) double loop did not (a dot product 7 us against 50 us).

@njit(**SERIAL)
def _residual(b, ax, r):
    rr = 0.0
    for k in range(r.shape[0]):
        rk = b[k] - ax[k]
        r[k] = rk
        rr += rk * rk
    return rr


def residual(b, x, ax, r):
    """r = b - A x, with ``ax`` = A x (all (N, 3), C-contiguous); returns r . r. ``x`` is not
    read: A x is given."""
    return _residual(_flat(b), _flat(ax), _flat(r))


@njit(**SERIAL)
def _precondition(r, diag, p):
    """p = r / diag; returns r . p."""
    rz = 0.0
    for k in range(r.shape[0]):
        z = r[k] / diag[k]
        p[k] = z
        rz += r[k] * z
    return rz


@njit(**SERIAL)
def _dot(p, ap):
    total = 0.0
    for k in range(p.shape[0]):
        total += p[k] * ap[k]
    return total


@njit(**SERIAL)
def _advance(x, r, p, ap, diag, step):
    """x += step p, r -= step A p; returns (r . z, r . r) with z = r / diag."""
    rz = 0.0
    rr = 0.0
    for k in range(x.shape[0]):
        x[k] += step * p[k]
        rk = r[k] - step * ap[k]
        r[k] = rk
        rz += rk * rk / diag[k]
        rr += rk * rk
    return rz, rr


@njit(**SERIAL)
def _direction(p, r, diag, beta):
    """p = r / diag + beta p."""
    for k in range(p.shape[0]):
        p[k] = r[k] / diag[k] + beta * p[k]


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
    diag = _flat(diagonal())
    rz = _precondition(rf, diag, pf)
    while rel > tolerance and it < max_iterations:
        ap = _flat(apply(p))
        pap = _dot(pf, ap)
        if pap <= 0.0:
            break
        rz_new, rr = _advance(xf, rf, pf, ap, diag, rz / pap)
        _direction(pf, rf, diag, rz_new / rz)
        rz = rz_new
        it += 1
        rel = math.sqrt(rr) / scale
    return CGResult(it, rel)
