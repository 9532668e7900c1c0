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
from .polynomial import evaluate


@njit(**DEVICE)
def cubic_coefficients(h):
    """Coefficients (1/h, c_a3, c_b3, c_a4, d_a2, d_b2, d_a3) of the form of
    ``rheosph.kernels.polynomial``: W = k (2 a^3 - 8 b^3), dW/dr = (6 k / h) (4 b^2 - a^2),
    k = 8 / (pi h^3), which is the piecewise form above on every interval."""
    k = 8.0 / (math.pi * h * h * h)
    return (1.0 / h, 2.0 * k, -8.0 * k, 0.0, -6.0 * k / h, 24.0 * k / h, 0.0)


@njit(**DEVICE)
def cubic_W(r, h):
    """Kernel value W(r, h) [1/m^3] for distance r [m] and support radius h [m]."""
    return evaluate(cubic_coefficients(h), r)[0]


@njit(**DEVICE)
def cubic_dW(r, h):
    """Radial derivative dW/dr [1/m^4]; multiply by x_ij / r for grad_i W."""
    return evaluate(cubic_coefficients(h), r)[1]
