"""Cubic spline kernel (Monaghan 1992) in 3D, written with the support radius h.

.. math::

    W(q) = \\frac{8}{\\pi h^3} \\begin{cases} 6q^3 - 6q^2 + 1 & 0 \\le q \\le 1/2 \\\\
                                 2 (1-q)^3 & 1/2 < q \\le 1 \\\\ 0 & q > 1 \\end{cases},
    \\qquad q = r / h.

This is the form SPlisHSPlasH uses (``CubicKernel``); it equals the textbook
M4 spline with smoothing length h/2.
"""

import math

from numba import njit

from .._numba import DEVICE


@njit(**DEVICE)
def cubic_W(r, h):
    """Kernel value W(r, h) [1/m^3] for distance r [m] and support radius h [m]."""
    q = r / h
    k = 8.0 / (math.pi * h * h * h)
    if q <= 0.5:
        q2 = q * q
        return k * (6.0 * q2 * q - 6.0 * q2 + 1.0)
    if q <= 1.0:
        t = 1.0 - q
        return k * 2.0 * t * t * t
    return 0.0


@njit(**DEVICE)
def cubic_dW(r, h):
    """Radial derivative dW/dr [1/m^4]; multiply by x_ij / r for grad_i W."""
    q = r / h
    l = 48.0 / (math.pi * h * h * h * h)
    if q <= 0.5:
        return l * q * (3.0 * q - 2.0)
    if q <= 1.0:
        t = 1.0 - q
        return -l * t * t
    return 0.0
