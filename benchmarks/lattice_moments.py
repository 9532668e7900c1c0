"""Kernel moments on the interior of a cubic lattice: why the projected strain-rate pair form
(Weiler et al. 2018) is anisotropic at small supports (docs/method.md).

    python benchmarks/lattice_moments.py

For each kernel and support h / dx prints D = sum V x^2 F (the second moment, 1 for an
isotropic continuum), the ratio sum x^4 F / r^2 over 3 sum x^2 z^2 F / r^2 (1 when the
fourth moments are isotropic) and 5 sum V x^2 z^2 F / r^2, the projected form's shear
viscosity relative to nominal; F = -W'(r) / r, V = 1 / sum W.
"""

import numpy as np

from rheosph.kernels import kernel_derivative, kernel_id, kernel_value


def moments(name, ratio):
    k = kernel_id(name)
    h = float(ratio)
    n = int(np.ceil(ratio))
    g = np.arange(-n, n + 1, dtype=float)
    x, y, z = (a.ravel() for a in np.meshgrid(g, g, g, indexing="ij"))
    r = np.sqrt(x**2 + y**2 + z**2)
    inside = r < h
    volume = 1.0 / sum(kernel_value(k, float(q), h) for q in r[inside])
    m = inside & (r > 0)
    F = np.array([-kernel_derivative(k, float(q), h) / q for q in r[m]])
    d2 = float((volume * x[m] ** 2 * F).sum())
    s4 = float((volume * x[m] ** 4 * F / r[m] ** 2).sum())
    s22 = float((volume * x[m] ** 2 * z[m] ** 2 * F / r[m] ** 2).sum())
    return d2, s4 / (3 * s22), 5 * s22


def main():
    print(f"{'kernel':<14} {'h/dx':>5} {'D':>7} {'S4/(3 S22)':>11} {'shear':>7}")
    for name in ("cubic_spline", "wendland_c2"):
        for ratio in (2.0, 2.5, 3.0):
            d2, aniso, shear = moments(name, ratio)
            print(f"{name:<14} {ratio:>5.1f} {d2:>7.4f} {aniso:>11.4f} {shear:>7.4f}")


if __name__ == "__main__":
    main()
