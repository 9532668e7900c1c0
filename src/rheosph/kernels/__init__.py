"""SPH smoothing kernels as Numba device functions, with a name registry.

Every kernel takes ``(r, h)`` with ``r`` the distance [m] and ``h`` the kernel
*support radius* [m] (W = 0 for r >= h). rheosph uses h = 2 x particle spacing
by default, so the paper's "smoothing radius 0.1 m" with "particle width
0.05 m" is h = 0.1 m here.

``W(r, h)`` has units 1/m^3; ``dW(r, h)`` is dW/dr [1/m^4]. The gradient of
W(x_i - x_j) with respect to x_i is ``dW(r, h) * x_ij / r`` (zero at r = 0).
"""

from .cubic_spline import cubic_W, cubic_dW
from .wendland import wendland_W, wendland_dW

#: name -> (W, dW); the scene's ``particles.kernel`` picks one
KERNELS = {
    "cubic_spline": (cubic_W, cubic_dW),
    "wendland_c2": (wendland_W, wendland_dW),
}


def get_kernel(name: str):
    """Return ``(W, dW)`` device functions for a kernel name (see ``KERNELS``)."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(f"unknown kernel {name!r} (allowed: {', '.join(KERNELS)})") from None


__all__ = ["KERNELS", "get_kernel", "cubic_W", "cubic_dW", "wendland_W", "wendland_dW"]
