"""SPH operators shared by every solver (layer 1).

All drivers take explicit arrays: fluid positions ``x`` (N,3) [m], boundary
positions ``xb`` (Nb,3) [m], the fluid-fluid CSR lists ``(ff_start, ff_idx)``
(self included for the density sums, ``density_alpha`` and ``within_support`` unless told
otherwise; the operators that take pair factors accept lists with or without it: its
factor is 0) and fluid-boundary lists ``(fb_start, fb_idx)``, the fluid
particle mass ``m`` [kg], the kernel support ``h`` [m], the kernel id
``W`` = ``dW`` (``rheosph.kernels.kernel_id``) and ``period`` (3,) [m] (0 = not
periodic), or None for a domain without periodic axes (the kernels then compile without
the minimum image: ``pair_offset``). They loop over fluid particles i, read neighbours j
and write only row i (gather, no races).

Pair conventions, used everywhere: ``x_ij = x_i - x_j`` (minimum image on
periodic axes), ``v_ij = v_i - v_j``, ``gradW_ij = grad_i W(x_ij) = dW(r) x_ij / r``.
"""

from .context import Discretisation
from .operators import (
    MORRIS_EPS,
    lattice_gradient_scale,
    lattice_mass,
    lattice_offsets,
    morris_lattice_scale,
    density_alpha,
    density_alpha_walls,
    grad_factors,
    laplacian_viscous_accel,
    pair_offset,
    pair_vector,
    periodic_lengths,
    strain_rate,
    within_support,
)
from .wall_pressure import add_divergence_of_uniform, divergence_all, pressure_accel_walls, wall_density, wall_diagonal

__all__ = [
    "MORRIS_EPS",
    "lattice_gradient_scale",
    "lattice_mass",
    "lattice_offsets",
    "morris_lattice_scale",
    "add_divergence_of_uniform",
    "Discretisation",
    "density_alpha",
    "density_alpha_walls",
    "grad_factors",
    "divergence_all",
    "laplacian_viscous_accel",
    "pair_offset",
    "pair_vector",
    "periodic_lengths",
    "pressure_accel_walls",
    "strain_rate",
    "wall_density",
    "wall_diagonal",
    "within_support",
]
