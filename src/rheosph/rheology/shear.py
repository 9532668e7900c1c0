"""Shear-rate convention of rheosph (the paper's, Zhang et al. 2017, Section 3.1).

The strain-rate tensor is gamma = grad v + (grad v)^T (no factor 1/2) and the shear rate
is its Frobenius norm

    gamma_dot = sqrt(gamma : gamma)
              = sqrt(gxx^2 + gyy^2 + gzz^2 + 2 (gxy^2 + gxz^2 + gyz^2))   [1/s].

Many texts and rheometers use sqrt(gamma : gamma / 2) instead, which is ours divided by
sqrt(2). For simple shear v = (G y, 0, 0), ours gives sqrt(2) G, the rheometer's G. Model
parameters fitted to rheometer data (K, m, ...) must be converted with
:func:`from_conventional_shear_rate` / :data:`CONVENTIONAL_FACTOR`, or the flow curve is
shifted by sqrt(2) in shear rate.

A symmetric tensor is stored as a 6-vector in the order (xx, yy, zz, xy, xz, yz); in 2-D
the z components are zero.

>>> import numpy as np
>>> grad_v = np.array([[0.0, 3.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # v = (3 y, 0, 0)
>>> gd = shear_rate_from_strain(strain6_from_velocity_gradient(grad_v))
>>> round(float(gd), 12), round(float(to_conventional_shear_rate(gd)), 12)
(4.242640687119, 3.0)
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rheosph._numba import DEVICE

__all__ = [
    "CONVENTIONAL_FACTOR",
    "frob6",
    "shear_rate6",
    "shear_rate_from_strain",
    "strain6_from_velocity_gradient",
    "to_conventional_shear_rate",
    "from_conventional_shear_rate",
]

#: gamma_dot (rheosph, sqrt(gamma:gamma)) = CONVENTIONAL_FACTOR * gamma_dot (sqrt(gamma:gamma/2))
CONVENTIONAL_FACTOR = math.sqrt(2.0)


@njit(**DEVICE)
def frob6(gxx, gyy, gzz, gxy, gxz, gyz):
    """Frobenius norm of a symmetric 3x3 tensor given by its 6 components.

    .. math:: \\|g\\| = \\sqrt{g_{xx}^2 + g_{yy}^2 + g_{zz}^2 + 2 (g_{xy}^2 + g_{xz}^2 + g_{yz}^2)}

    Parameters
    ----------
    gxx, gyy, gzz, gxy, gxz, gyz : float
        Tensor components (any unit).

    Returns
    -------
    float
        The norm, in the unit of the components.
    """
    return math.sqrt(
        gxx * gxx + gyy * gyy + gzz * gzz + 2.0 * (gxy * gxy + gxz * gxz + gyz * gyz)
    )


@njit(**DEVICE)
def shear_rate6(gxx, gyy, gzz, gxy, gxz, gyz):
    """Shear rate gamma_dot = sqrt(gamma : gamma) [1/s] from the components of gamma.

    Device twin of :func:`shear_rate_from_strain`. ``gamma = grad v + grad v^T`` [1/s]
    (no factor 1/2), components in the order xx, yy, zz, xy, xz, yz.

    Parameters
    ----------
    gxx, gyy, gzz, gxy, gxz, gyz : float
        Components of gamma [1/s].

    Returns
    -------
    float
        gamma_dot [1/s].
    """
    return frob6(gxx, gyy, gzz, gxy, gxz, gyz)


def shear_rate_from_strain(gamma6) -> np.ndarray:
    """Shear rate gamma_dot = sqrt(gamma : gamma) [1/s] of each row of ``gamma6``.

    Parameters
    ----------
    gamma6 : array_like, shape (..., 6)
        Strain-rate tensor gamma = grad v + grad v^T [1/s], components
        (xx, yy, zz, xy, xz, yz).

    Returns
    -------
    numpy.ndarray, shape (...)
        gamma_dot [1/s].
    """
    g = np.asarray(gamma6, dtype=np.float64)
    if g.shape[-1:] != (6,):
        raise ValueError(f"gamma6 must have a last axis of length 6, got shape {g.shape}")
    diag = g[..., 0] ** 2 + g[..., 1] ** 2 + g[..., 2] ** 2
    off = g[..., 3] ** 2 + g[..., 4] ** 2 + g[..., 5] ** 2
    return np.sqrt(diag + 2.0 * off)


def strain6_from_velocity_gradient(grad_v) -> np.ndarray:
    """gamma = grad v + grad v^T as 6-vectors (xx, yy, zz, xy, xz, yz).

    Parameters
    ----------
    grad_v : array_like, shape (..., 3, 3) or (..., 2, 2)
        Velocity gradient [1/s]; its index order does not matter, gamma is symmetric.
        A 2-D gradient gets zero z components.

    Returns
    -------
    numpy.ndarray, shape (..., 6)
        gamma [1/s].
    """
    L = np.asarray(grad_v, dtype=np.float64)
    d = L.shape[-1]
    if L.shape[-2:] not in ((2, 2), (3, 3)):
        raise ValueError(f"grad_v must end in (2, 2) or (3, 3), got shape {L.shape}")
    if d == 2:
        L3 = np.zeros(L.shape[:-2] + (3, 3))
        L3[..., :2, :2] = L
        L = L3
    g = L + np.swapaxes(L, -1, -2)
    return np.stack(
        [g[..., 0, 0], g[..., 1, 1], g[..., 2, 2], g[..., 0, 1], g[..., 0, 2], g[..., 1, 2]],
        axis=-1,
    )


def to_conventional_shear_rate(gamma_dot):
    """rheosph's gamma_dot -> the conventional sqrt(gamma:gamma/2) (divide by sqrt(2)).

    Parameters
    ----------
    gamma_dot : array_like
        Shear rate in the rheosph convention [1/s].

    Returns
    -------
    numpy.ndarray
        Conventional (rheometer) shear rate [1/s].
    """
    return np.asarray(gamma_dot, dtype=np.float64) / CONVENTIONAL_FACTOR


def from_conventional_shear_rate(gamma_dot_conv):
    """Conventional (rheometer) shear rate -> rheosph's gamma_dot (multiply by sqrt(2)).

    Parameters
    ----------
    gamma_dot_conv : array_like
        Shear rate sqrt(gamma:gamma/2), for simple shear the rheometer's dv/dy [1/s].

    Returns
    -------
    numpy.ndarray
        gamma_dot = sqrt(gamma:gamma) [1/s].
    """
    return np.asarray(gamma_dot_conv, dtype=np.float64) * CONVENTIONAL_FACTOR
