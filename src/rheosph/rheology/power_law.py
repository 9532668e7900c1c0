"""Ostwald-de Waele power law with a clamp: mu = clamp(K gamma_dot^(n - 1), mu_min, mu_max).

The bare power law is infinite (n < 1) or zero (n > 1) at rest; the clamp keeps mu
finite and bounded, which the implicit viscosity solve and the time-step limit need.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba import njit

from rheosph._numba import DEVICE
from rheosph.rheology.base import Rheology, RheologyConfigError, param, power

__all__ = ["PowerLaw", "power_law_mu", "power_law_dmu"]


@njit(**DEVICE)
def power_law_mu(gamma_dot, params):
    """Clamped power law.

    .. math:: \\mu = \\min(\\max(K \\dot\\gamma^{n-1}, \\mu_{min}), \\mu_{max})

    At gamma_dot = 0 the bare law's limit is used (inf for n < 1, 0 for n > 1, K for
    n = 1) before clamping, so mu(0) is mu_max, mu_min or clamp(K), never inf.

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[K, n, mu_min, mu_max]``.

    Returns
    -------
    float
        Viscosity [mu].
    """
    K = params[0]
    n = params[1]
    mu_min = params[2]
    mu_max = params[3]
    if gamma_dot > 0.0:
        mu = K * power(gamma_dot, n - 1.0)
    elif n < 1.0:
        mu = mu_max
    elif n > 1.0:
        mu = mu_min
    else:
        mu = K
    return min(max(mu, mu_min), mu_max)


@njit(**DEVICE)
def power_law_dmu(gamma_dot, params):
    """d mu / d gamma_dot of the clamped power law.

    (n - 1) K gamma_dot^(n - 2) where mu_min < K gamma_dot^(n-1) < mu_max, 0 where the
    clamp is active (and at gamma_dot = 0, which is always clamped unless n = 1).

    Parameters
    ----------
    gamma_dot : float
        Shear rate [1/s], >= 0.
    params : float64[::1]
        ``[K, n, mu_min, mu_max]``.

    Returns
    -------
    float
        Derivative [mu s].
    """
    if gamma_dot <= 0.0:
        return 0.0
    n = params[1]
    mu = params[0] * power(gamma_dot, n - 1.0)
    if mu <= params[2] or mu >= params[3]:
        return 0.0
    return (n - 1.0) * mu / gamma_dot


@dataclass(frozen=True)
class PowerLaw(Rheology):
    """Power-law fluid with clamped viscosity, mu = clamp(K gamma_dot^(n - 1), mu_min, mu_max).

    Parameters
    ----------
    K : float
        Consistency [mu s^(n-1)] (Pa s^n dynamic, m^2 s^(n-2) kinematic), > 0.
    n : float
        Flow index [-], > 0 (< 1 thinning, > 1 thickening).
    mu_min, mu_max : float
        Clamp bounds [mu], 0 <= mu_min <= mu_max, finite.
        ``params = [K, n, mu_min, mu_max]``.

    Examples
    --------
    >>> m = PowerLaw(K=0.5, n=0.5, mu_min=0.01, mu_max=10.0)
    >>> [float(x) for x in m.viscosity([0.0, 1.0, 1e6])]
    [10.0, 0.5, 0.01]
    """

    name = "power_law"
    _twins = (power_law_mu, power_law_dmu)

    K: float = param("[mu] s^(n-1)", "consistency index", lo_open=True)
    n: float = param("-", "flow index (< 1 thinning, > 1 thickening)", lo_open=True)
    mu_min: float = param("[mu]", "lower clamp of the viscosity")
    mu_max: float = param("[mu]", "upper clamp of the viscosity")

    def _check(self) -> None:
        if self.mu_min > self.mu_max:
            allowed = f"mu_min <= mu_max = {self.mu_max:g}"
            raise RheologyConfigError(
                f"{self.name}: parameter 'mu_min' = {self.mu_min!r} exceeds mu_max; "
                f"allowed: {allowed}",
                "mu_min",
                allowed,
            )
