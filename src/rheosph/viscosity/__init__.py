"""Viscosity solvers. ``implicit``: the paper's Sec. 5 solve (CG on the strain-rate form). ``explicit``: sigma = mu(gamma_dot) gamma applied with the
current velocities (Eq. 10, the Andrade et al. 2014 baseline and the Newtonian path)."""

from .explicit import ExplicitViscosity
from .implicit import ImplicitViscosity

__all__ = ["ExplicitViscosity", "ImplicitViscosity"]
