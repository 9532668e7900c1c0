"""Wendland C2 kernel (Wendland 1995) in 3D with support radius h.

.. math::

    W(q) = \\frac{21}{2 \\pi h^3} (1 - q)^4 (1 + 4 q), \\quad 0 \\le q = r/h \\le 1.

Its gradient has no zero crossing inside the support, which avoids the pairing
instability of the cubic spline at large neighbour counts.
"""

import math

from numba import njit

from .._numba import DEVICE


@njit(**DEVICE)
def wendland_W(r, h):
    """Kernel value W(r, h) [1/m^3] for distance r [m] and support radius h [m]."""
    q = r / h
    if q >= 1.0:
        return 0.0
    t = 1.0 - q
    t2 = t * t
    return 21.0 / (2.0 * math.pi * h * h * h) * t2 * t2 * (1.0 + 4.0 * q)


@njit(**DEVICE)
def wendland_dW(r, h):
    """Radial derivative dW/dr [1/m^4]: -210/(pi h^4) q (1-q)^3."""
    q = r / h
    if q >= 1.0:
        return 0.0
    t = 1.0 - q
    return -210.0 / (math.pi * h * h * h * h) * q * t * t * t
