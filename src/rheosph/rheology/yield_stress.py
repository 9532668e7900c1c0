"""Viscoplastic (yield-stress) models with Papanastasiou regularisation: Bingham,
Herschel-Bulkley, Casson.

Papanastasiou, T. C. "Flows of materials with yield". J. Rheol. 31 (1987) 385-404.
https://doi.org/10.1122/1.549926

The unregularised apparent viscosity tau_y / gamma_dot is infinite at rest. It is
replaced by tau_y (1 - exp(-m gamma_dot)) / gamma_dot = tau_y m g(m gamma_dot) with

    g(x) = (1 - exp(-x)) / x,   g(0) = 1,

which is bounded (by tau_y m) and smooth, and differs from the unregularised term by a
factor 1 - exp(-m gamma_dot): negligible once gamma_dot >> 1/m. g and g' are evaluated
without cancellation (expm1, and a series for g' near 0), so mu and dmu are exact at
gamma_dot = 0 and finite for every gamma_dot >= 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from rheosph._numba import DEVICE
from rheosph.rheology.base import Rheology, param, power

__all__ = [
    "Bingham",
    "HerschelBulkley",
    "Casson",
    "bingham_mu",
    "bingham_dmu",
    "herschel_bulkley_mu",
    "herschel_bulkley_dmu",
    "casson_mu",
    "casson_dmu",
]

# below this x the closed form of g'(x) loses digits to cancellation (its numerator is
# ~ -x^2/2); the 6-term series is accurate to ~1e-16 relative there
_SERIES_X = 1e-2


@njit(**DEVICE)
def _papa_g(x):
    """g(x) = (1 - exp(-x)) / x, g(0) = 1.

    Parameters
    ----------
    x : float
        m gamma_dot [-], >= 0.

    Returns
    -------
    float
        g(x), in (0, 1].
    """
    if x > 0.0:
        return -math.expm1(-x) / x
    return 1.0


@njit(**DEVICE)
def _papa_dg(x):
    """g'(x) = (exp(-x) (1 + x) - 1) / x^2, g'(0) = -1/2.

    Parameters
    ----------
    x : float
        m gamma_dot [-], >= 0.

    Returns
    -------
    float
        g'(x), in [-1/2, 0).
    """
    if x < _SERIES_X:
        # sum_k>=1 (-1)^k k x^(k-1) / (k+1)!
        c = 1.0 / 30.0 + x * (-1.0 / 144.0 + x / 840.0)
        return -0.5 + x * (1.0 / 3.0 + x * (-0.125 + x * c))
    return (math.exp(-x) * (1.0 + x) - 1.0) / (x * x)


@njit(**DEVICE)
def bingham_mu(gamma_dot, params):
    """Regularised Bingham viscosity.

    .. math:: \\mu = \\mu_p + \\tau_y \\frac{1 - e^{-m\\dot\\gamma}}{\\dot\\gamma},
              \\qquad \\mu(0) = \\mu_p + \\tau_y m

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, mu_p, m]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    m = params[2]
    return params[1] + params[0] * m * _papa_g(m * gamma_dot)


@njit(**DEVICE)
def bingham_dmu(gamma_dot, params):
    """d mu / d gamma_dot = tau_y m^2 g'(m gamma_dot); -tau_y m^2 / 2 at 0.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, mu_p, m]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    m = params[2]
    return params[0] * m * m * _papa_dg(m * gamma_dot)


@njit(**DEVICE)
def herschel_bulkley_mu(gamma_dot, params):
    """Regularised Herschel-Bulkley viscosity.

    .. math:: \\mu = K \\max(\\dot\\gamma, \\dot\\gamma_{min})^{n-1}
              + \\tau_y \\frac{1 - e^{-m\\dot\\gamma}}{\\dot\\gamma}

    The floor keeps the power part finite at rest for n < 1 (and its derivative for
    n < 2); it changes mu only below gd_min.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, K, n, m, gd_min]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    m = params[3]
    g = max(gamma_dot, params[4])
    return params[1] * power(g, params[2] - 1.0) + params[0] * m * _papa_g(m * gamma_dot)


@njit(**DEVICE)
def herschel_bulkley_dmu(gamma_dot, params):
    """d mu / d gamma_dot of the regularised Herschel-Bulkley model.

    K (n - 1) gamma_dot^(n - 2) + tau_y m^2 g'(m gamma_dot); the power part contributes
    0 below gd_min, where it is constant.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, K, n, m, gd_min]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    m = params[3]
    n = params[2]
    d = params[0] * m * m * _papa_dg(m * gamma_dot)
    if gamma_dot > params[4]:
        d += params[1] * (n - 1.0) * power(gamma_dot, n - 2.0)
    return d


@njit(**DEVICE)
def casson_mu(gamma_dot, params):
    """Regularised Casson viscosity (square-root form).

    .. math:: \\mu = \\left(\\sqrt{\\mu_p} + \\sqrt{\\tau_y / \\dot\\gamma}
              \\sqrt{1 - e^{-m\\dot\\gamma}}\\right)^2
              = \\left(\\sqrt{\\mu_p} + \\sqrt{\\tau_y m\\, g(m\\dot\\gamma)}\\right)^2,
              \\qquad \\mu(0) = (\\sqrt{\\mu_p} + \\sqrt{\\tau_y m})^2

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, mu_p, m]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    m = params[2]
    s = math.sqrt(params[0] * m * _papa_g(m * gamma_dot))
    a = math.sqrt(params[1]) + s
    return a * a


@njit(**DEVICE)
def casson_dmu(gamma_dot, params):
    """d mu / d gamma_dot of the regularised Casson model.

    With s = sqrt(tau_y m g(x)), x = m gamma_dot:
    dmu = (sqrt(mu_p) + s) tau_y m^2 g'(x) / s; 0 when tau_y = 0 (then s = 0).
    At gamma_dot = 0: -(sqrt(mu_p) + sqrt(tau_y m)) sqrt(tau_y m) m / 2.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[tau_y, mu_p, m]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    tau_y = params[0]
    m = params[2]
    x = m * gamma_dot
    s = math.sqrt(tau_y * m * _papa_g(x))
    if s <= 0.0:
        return 0.0
    return (math.sqrt(params[1]) + s) * tau_y * m * m * _papa_dg(x) / s


_M_DOC = "Papanastasiou regularisation exponent; exact model for gamma_dot >> 1/m"


@dataclass(frozen=True)
class Bingham(Rheology):
    """Bingham plastic, Papanastasiou-regularised.

    mu = mu_p + tau_y (1 - exp(-m gamma_dot)) / gamma_dot, mu(0) = mu_p + tau_y m.

    Parameters
    ----------
    tau_y : float
        Yield stress [mu/s] (Pa dynamic, m^2/s^2 kinematic), >= 0.
    mu_p : float
        Plastic viscosity [mu], >= 0.
    m : float
        Regularisation exponent [s], > 0; the resting viscosity is mu_p + tau_y m.
        ``params = [tau_y, mu_p, m]``.

    Examples
    --------
    >>> float(Bingham(tau_y=2.0, mu_p=0.1, m=100.0).viscosity(0.0))
    200.1
    """

    name = "bingham"
    _twins = (bingham_mu, bingham_dmu)

    tau_y: float = param("[mu]/s", "yield stress")
    mu_p: float = param("[mu]", "plastic viscosity")
    m: float = param("s", _M_DOC, lo_open=True)


@dataclass(frozen=True)
class HerschelBulkley(Rheology):
    """Herschel-Bulkley fluid, Papanastasiou-regularised.

    mu = K max(gamma_dot, gd_min)^(n - 1) + tau_y (1 - exp(-m gamma_dot)) / gamma_dot.

    Parameters
    ----------
    tau_y : float
        Yield stress [mu/s], >= 0.
    K : float
        Consistency [mu s^(n-1)], >= 0.
    n : float
        Flow index [-], > 0.
    m : float
        Regularisation exponent [s], > 0.
    gd_min : float, default 1e-6
        Floor [1/s], > 0, of the shear rate in the power part.
        ``params = [tau_y, K, n, m, gd_min]``.
    """

    name = "herschel_bulkley"
    _twins = (herschel_bulkley_mu, herschel_bulkley_dmu)

    tau_y: float = param("[mu]/s", "yield stress")
    K: float = param("[mu] s^(n-1)", "consistency index")
    n: float = param("-", "flow index (< 1 thinning)", lo_open=True)
    m: float = param("s", _M_DOC, lo_open=True)
    gd_min: float = param("1/s", "shear-rate floor of the power part", default=1e-6, lo_open=True)


@dataclass(frozen=True)
class Casson(Rheology):
    """Casson fluid, Papanastasiou-regularised (square-root form).

    mu = (sqrt(mu_p) + sqrt(tau_y / gamma_dot) sqrt(1 - exp(-m gamma_dot)))^2,
    mu(0) = (sqrt(mu_p) + sqrt(tau_y m))^2.

    Parameters
    ----------
    tau_y : float
        Yield stress [mu/s], >= 0.
    mu_p : float
        Casson (high-shear) viscosity [mu], >= 0.
    m : float
        Regularisation exponent [s], > 0. ``params = [tau_y, mu_p, m]``.
    """

    name = "casson"
    _twins = (casson_mu, casson_dmu)

    tau_y: float = param("[mu]/s", "yield stress")
    mu_p: float = param("[mu]", "Casson viscosity")
    m: float = param("s", _M_DOC, lo_open=True)
