"""Cross viscosity model: mu = mu_inf + (mu0 - mu_inf) / (1 + (K gamma_dot)^n).

Cross, M. M. "Rheology of non-Newtonian fluids: a new flow equation for pseudoplastic
systems". J. Colloid Sci. 20 (1965) 417-437. https://doi.org/10.1016/0095-8522(65)90022-X

K is a time constant (1/K is the shear rate where mu is halfway between mu0 and
mu_inf) and n > 0 the rate exponent (the power-law region has slope mu ~ gamma_dot^-n).
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from rheosph._numba import DEVICE
from rheosph.rheology.base import Rheology, param, power

__all__ = ["Cross", "cross_mu", "cross_dmu"]


@njit(**DEVICE)
def cross_mu(gamma_dot, params):
    """Cross viscosity.

    .. math:: \\mu = \\mu_\\infty + \\frac{\\mu_0 - \\mu_\\infty}{1 + (K \\dot\\gamma)^n}

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[mu0, mu_inf, K, n, gd_min]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    u = power(params[2] * gamma_dot, params[3])
    return params[1] + (params[0] - params[1]) / (1.0 + u)


@njit(**DEVICE)
def cross_dmu(gamma_dot, params):
    """d mu / d gamma_dot of the Cross model.

    With g = max(gamma_dot, gd_min) and u = (K g)^n:

    .. math:: \\frac{d\\mu}{d\\dot\\gamma} = -(\\mu_0 - \\mu_\\infty) \\frac{n}{g}
              \\frac{u}{(1+u)^2}

    u / (1 + u)^2 equals t / (1 + t)^2 with t = min(u, 1/u), which stays finite when u
    overflows. The exact derivative is infinite at 0 for n < 1, hence the floor.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[mu0, mu_inf, K, n, gd_min]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    n = params[3]
    g = max(gamma_dot, params[4])
    u = power(params[2] * g, n)
    t = u if u <= 1.0 else 1.0 / u
    return -(params[0] - params[1]) * n / g * (t / ((1.0 + t) * (1.0 + t)))


@dataclass(frozen=True)
class Cross(Rheology):
    """Cross model, mu = mu_inf + (mu0 - mu_inf) / (1 + (K gamma_dot)^n).

    Parameters
    ----------
    mu0 : float
        Zero-shear viscosity [mu], >= 0.
    mu_inf : float
        Infinite-shear viscosity [mu], >= 0 (may exceed mu0).
    K : float
        Time constant [s], >= 0.
    n : float
        Rate exponent [-], > 0.
    gd_min : float, default 1e-6
        Shear rate [1/s], > 0, below which ``dmu`` is frozen.
        ``params = [mu0, mu_inf, K, n, gd_min]``.

    Examples
    --------
    >>> float(Cross(mu0=1.0, mu_inf=0.0, K=2.0, n=0.7).viscosity(0.5))
    0.5
    """

    name = "cross"
    _twins = (cross_mu, cross_dmu)

    mu0: float = param("[mu]", "zero-shear viscosity")
    mu_inf: float = param("[mu]", "infinite-shear viscosity")
    K: float = param("s", "time constant; mu is halfway at gamma_dot = 1/K")
    n: float = param("-", "rate exponent", lo_open=True)
    gd_min: float = param(
        "1/s", "shear rate below which dmu is frozen", default=1e-6, lo_open=True
    )
