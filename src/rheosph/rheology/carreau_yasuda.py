"""Carreau-Yasuda viscosity, Eq. 3 of Zhang, Ban, Wang, Liu (2017).

Zhang, Y.; Ban, X.; Wang, X.; Liu, X. "An Implicit Non-Newtonian SPH Fluid Solver".
Symmetry 2017, 9(2), 26. https://doi.org/10.3390/sym9020026

    mu(gamma_dot) = mu_inf + (mu0 - mu_inf) * (1 + (K gamma_dot)^alpha)^((n - 1) / alpha)

n < 1 thins from mu0 (gamma_dot -> 0) to mu_inf (gamma_dot -> inf); n = 1 or K = 0 is
Newtonian with mu0; n > 1 thickens without bound, like gamma_dot^(n - 1). The paper's
row 5b has mu0 < mu_inf, which is allowed (then n < 1 thickens from mu0 to mu_inf).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from rheosph._numba import DEVICE
from rheosph.rheology.base import Rheology, param, power

__all__ = ["CarreauYasuda", "carreau_yasuda_mu", "carreau_yasuda_dmu"]


@njit(**DEVICE)
def carreau_yasuda_mu(gamma_dot, params):
    """Carreau-Yasuda viscosity (Eq. 3).

    .. math:: \\mu = \\mu_\\infty + (\\mu_0 - \\mu_\\infty)
              (1 + (K \\dot\\gamma)^\\alpha)^{(n-1)/\\alpha}

    Finite for every gamma_dot >= 0 (mu(0) = mu0); no floor is needed.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[mu0, mu_inf, K, alpha, n, gd_min]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    mu0 = params[0]
    mu_inf = params[1]
    alpha = params[3]
    u = power(params[2] * gamma_dot, alpha)
    return mu_inf + (mu0 - mu_inf) * power(1.0 + u, (params[4] - 1.0) / alpha)


@njit(**DEVICE)
def carreau_yasuda_dmu(gamma_dot, params):
    """d mu / d gamma_dot of the Carreau-Yasuda model.

    With u = (K g)^alpha and g = max(gamma_dot, gd_min):

    .. math:: \\frac{d\\mu}{d\\dot\\gamma} = (\\mu_0 - \\mu_\\infty) \\frac{n-1}{g}
              \\frac{u}{1+u} (1+u)^{(n-1)/\\alpha}

    The exact derivative behaves like gamma_dot^(alpha - 1) at 0, infinite for
    alpha < 1, so below ``gd_min`` it is frozen at its value at ``gd_min`` (finite,
    right sign). u / (1 + u) is formed so that u = inf gives 1, not NaN.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[mu0, mu_inf, K, alpha, n, gd_min]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    mu0 = params[0]
    mu_inf = params[1]
    alpha = params[3]
    n = params[4]
    g = max(gamma_dot, params[5])
    u = power(params[2] * g, alpha)
    if u <= 1.0:
        frac = u / (1.0 + u)
    else:
        frac = 1.0 / (1.0 + 1.0 / u)
    return (mu0 - mu_inf) * (n - 1.0) / g * frac * power(1.0 + u, (n - 1.0) / alpha)


@dataclass(frozen=True)
class CarreauYasuda(Rheology):
    """Carreau-Yasuda model, Eq. 3 of Zhang et al. (2017).

    mu = mu_inf + (mu0 - mu_inf) (1 + (K gamma_dot)^alpha)^((n - 1) / alpha).
    The paper's Table 3 fluid is
    ``CarreauYasuda(mu0=2.0, mu_inf=0.2, K=1.0, alpha=0.5, n=-0.5)`` (m^2/s).

    Parameters
    ----------
    mu0 : float
        Zero-shear viscosity [m^2/s or Pa s], >= 0.
    mu_inf : float
        Infinite-shear viscosity [same], >= 0 (may exceed mu0).
    K : float
        Time constant [s], >= 0; 1/K is the shear rate where the transition starts.
    alpha : float
        Transition sharpness [-], > 0.
    n : float
        Power-law index [-], any finite value (< 1 thinning, 1 Newtonian, > 1 thickening).
    gd_min : float, default 1e-6
        Shear rate [1/s], > 0, below which ``dmu`` is frozen (the viscosity itself is
        exact down to 0). ``params = [mu0, mu_inf, K, alpha, n, gd_min]``.

    Examples
    --------
    >>> m = CarreauYasuda(mu0=2.0, mu_inf=0.2, K=1.0, alpha=0.5, n=-0.5)
    >>> float(m.viscosity(0.0)), round(float(m.viscosity(1.0)), 6)
    (2.0, 0.425)
    """

    name = "carreau_yasuda"
    _twins = (carreau_yasuda_mu, carreau_yasuda_dmu)

    mu0: float = param("[mu]", "zero-shear viscosity")
    mu_inf: float = param("[mu]", "infinite-shear viscosity")
    K: float = param("s", "time constant; 1/K is the onset shear rate")
    alpha: float = param("-", "transition sharpness (Yasuda exponent)", lo_open=True)
    n: float = param("-", "power-law index (< 1 thinning, > 1 thickening)", lo=-math.inf)
    gd_min: float = param(
        "1/s", "shear rate below which dmu is frozen", default=1e-6, lo_open=True
    )
