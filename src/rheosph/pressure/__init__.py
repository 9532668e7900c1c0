"""Pressure solvers: the per-particle-stiffness projection of the paper (Algorithm 1)."""

from .projection import PressureProjection, ProjectionResult

__all__ = ["PressureProjection", "ProjectionResult"]
