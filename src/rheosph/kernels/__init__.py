"""SPH smoothing kernels as Numba device functions, with a name registry.

Every kernel takes ``(r, h)`` with ``r`` the distance [m] and ``h`` the kernel
*support radius* [m] (W = 0 for r >= h). rheosph uses h = 2 x particle spacing
by default, so the paper's "smoothing radius 0.1 m" with "particle width
0.05 m" is h = 0.1 m here.

``W(r, h)`` has units 1/m^3; ``dW(r, h)`` is dW/dr [1/m^4]. The gradient of
W(x_i - x_j) with respect to x_i is ``dW(r, h) * x_ij / r`` (zero at r = 0).
"""

from numba import njit

from .._numba import DEVICE
from .cubic_spline import cubic_W, cubic_coefficients, cubic_dW
from .polynomial import evaluate
from .wendland import wendland_W, wendland_coefficients, wendland_dW

#: name -> (W, dW); the scene's ``particles.kernel`` picks one
KERNELS = {
    "cubic_spline": (cubic_W, cubic_dW),
    "wendland_c2": (wendland_W, wendland_dW),
}


#: name -> integer id, the form in which the operators receive the kernel. Passing the
#: dispatchers themselves as arguments (pynndescent's way) works, but with numba 0.68 a
#: function compiled for a dispatcher argument is recompiled in every new process instead
#: of being loaded from the cache (numba issue 9237): 8 s before the first step. A branch
#: on an integer costs nothing measurable and caches.
KERNEL_IDS = {"cubic_spline": 0, "wendland_c2": 1}


@njit(**DEVICE)
def kernel_value(kid, r, h):
    """W(r, h) [1/m^3] of kernel ``kid`` (see ``KERNEL_IDS``)."""
    if kid == 1:
        return wendland_W(r, h)
    return cubic_W(r, h)


@njit(**DEVICE)
def kernel_derivative(kid, r, h):
    """dW/dr(r, h) [1/m^4] of kernel ``kid`` (see ``KERNEL_IDS``)."""
    if kid == 1:
        return wendland_dW(r, h)
    return cubic_dW(r, h)


@njit(**DEVICE)
def _coefficients(kid, h):
    if kid == 1:
        return wendland_coefficients(h)
    return cubic_coefficients(h)


@njit(**DEVICE)
def kernel_coefficients(W, dW, h):
    """Coefficients for ``kernel_pair``: the value of kernel ``W`` and the derivative of
    kernel ``dW`` (ids, see ``KERNEL_IDS``) at support radius h [m]. A pair pass computes
    them once, outside its loops."""
    cw = _coefficients(W, h)
    cd = _coefficients(dW, h)
    return (cw[0], cw[1], cw[2], cw[3], cd[4], cd[5], cd[6])


@njit(**DEVICE)
def kernel_pair(c, r):
    """(W(r) [1/m^3], dW/dr(r) [1/m^4]) for coefficients ``c`` (``kernel_coefficients``):
    one branch-free evaluation (``rheosph.kernels.polynomial``)."""
    return evaluate(c, r)


def kernel_id(name: str) -> int:
    """Integer id of a kernel name, for the operators."""
    get_kernel(name)
    return KERNEL_IDS[name]


def get_kernel(name: str):
    """Return ``(W, dW)`` device functions for a kernel name (see ``KERNELS``)."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(f"unknown kernel {name!r} (allowed: {', '.join(KERNELS)})") from None


__all__ = ["KERNELS", "KERNEL_IDS", "get_kernel", "kernel_id", "kernel_value", "kernel_derivative",
           "kernel_coefficients", "kernel_pair", "cubic_W", "cubic_dW", "wendland_W", "wendland_dW"]
