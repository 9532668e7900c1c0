"""Wendland C2 kernel (Wendland 1995) in 3D with support radius h.

.. math::

    W(q) = \\frac{21}{2 \\pi h^3} (1 - q)^4 (1 + 4 q), \\quad 0 \\le q = r/h \\le 1.

Its gradient has no zero crossing inside the support, which avoids the pairing
instability of the cubic spline at large neighbour counts.
"""

import math

from numba import njit

from .._numba import DEVICE
from .polynomial import evaluate


@njit(**DEVICE)
def wendland_coefficients(h):
    """Coefficients (1/h, c_a3, c_b3, c_a4, d_a2, d_b2, d_a3) of the form of
    ``rheosph.kernels.polynomial``: W = k a^4 (1 + 4 q), dW/dr = -(20 k / h) q a^3,
    k = 21 / (2 pi h^3)."""
    k = 21.0 / (2.0 * math.pi * h * h * h)
    return (1.0 / h, 0.0, 0.0, k, 0.0, 0.0, -20.0 * k / h)


@njit(**DEVICE)
def wendland_W(r, h):
    """Kernel value W(r, h) [1/m^3] for distance r [m] and support radius h [m]."""
    return evaluate(wendland_coefficients(h), r)[0]


@njit(**DEVICE)
def wendland_dW(r, h):
    """Radial derivative dW/dr [1/m^4]: -210/(pi h^4) q (1-q)^3."""
    return evaluate(wendland_coefficients(h), r)[1]
