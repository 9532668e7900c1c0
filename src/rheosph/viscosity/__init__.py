"""Viscosity solvers. ``implicit``: the paper's Sec. 5 solve, conjugate gradients on the Morris
pair Laplacian with the (grad v)^T part of the generalized-Newtonian stress deferred to the
right-hand side (``viscosity.operator = "stress"``). ``explicit``: the same operator applied
once with the current velocities (the Andrade et al. 2014 baseline and the water path).
``select``: which of the two a scene gets (``from_config``)."""

from .explicit import ExplicitViscosity
from .implicit import ImplicitViscosity
from .select import from_config, solves_implicitly, zero_shear_viscosity

__all__ = ["ExplicitViscosity", "ImplicitViscosity", "from_config", "solves_implicitly", "zero_shear_viscosity"]
