"""Viscosity solvers. ``explicit``: sigma = mu(gamma_dot) gamma applied with the
current velocities (Eq. 10, the Andrade et al. 2014 baseline and the Newtonian path)."""

from .explicit import ExplicitViscosity

__all__ = ["ExplicitViscosity"]
