"""Newtonian fluid: constant viscosity, mu(gamma_dot) = mu."""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from rheosph._numba import DEVICE
from rheosph.rheology.base import Rheology, param

__all__ = ["Newtonian", "newtonian_mu", "newtonian_dmu"]


@njit(**DEVICE)
def newtonian_mu(gamma_dot, params):
    """mu = params[0] for every shear rate.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s] (unused).
    params : float64[::1]
        ``[mu]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    return params[0]


@njit(**DEVICE)
def newtonian_dmu(gamma_dot, params):
    """d mu / d gamma_dot = 0.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s] (unused).
    params : float64[::1]
        ``[mu]`` (unused).

    Returns
    -------
    float
        0.0.
    """
    return 0.0


@dataclass(frozen=True)
class Newtonian(Rheology):
    """Newtonian fluid, mu(gamma_dot) = mu.

    Parameters
    ----------
    mu : float
        Viscosity [m^2/s or Pa s], >= 0. ``params = [mu]``.
    """

    name = "newtonian"
    _twins = (newtonian_mu, newtonian_dmu)

    mu: float = param("[mu]", "constant viscosity")
