"""Tests of rheosph.rheology: formulas, limits, derivatives, device twins, registry, shear rate.

Reference formulas are written here again, independently of the package, and evaluated
in np.longdouble (80-bit on x86-64) so that finite differences resolve the derivative
even on plateaus, where mu changes little.
"""

import doctest
import math

import numpy as np
import pytest
from numba import njit, prange, types

import rheosph.rheology as rh
from rheosph.rheology.base import power
from rheosph.rheology import (
    MODELS,
    MU_FUNCTION_TYPE,
    Bingham,
    CarreauYasuda,
    Casson,
    Cross,
    HerschelBulkley,
    Newtonian,
    PowerLaw,
    RheologyConfigError,
    from_config,
)

LD = np.longdouble
EPS_LD = float(np.finfo(LD).eps)

TABLE3 = CarreauYasuda(mu0=2.0, mu_inf=0.2, K=1.0, alpha=0.5, n=-0.5)

CASES = [
    Newtonian(mu=0.2),
    TABLE3,
    CarreauYasuda(mu0=0.2, mu_inf=2.0, K=1.0, alpha=0.5, n=-0.5),  # paper row 5b
    CarreauYasuda(mu0=1.0, mu_inf=0.01, K=0.1, alpha=2.0, n=0.3),
    CarreauYasuda(mu0=0.5, mu_inf=0.0, K=3.0, alpha=1.0, n=1.5),  # thickening
    PowerLaw(K=0.5, n=0.5, mu_min=1e-3, mu_max=1e2),
    PowerLaw(K=0.5, n=1.6, mu_min=1e-2, mu_max=1e3),
    Cross(mu0=1.0, mu_inf=1e-3, K=10.0, n=0.7),
    Cross(mu0=1.0, mu_inf=0.1, K=0.5, n=2.0),
    Bingham(tau_y=2.0, mu_p=0.1, m=100.0),
    HerschelBulkley(tau_y=2.0, K=0.5, n=0.5, m=100.0),
    HerschelBulkley(tau_y=1.0, K=0.3, n=1.5, m=10.0),
    Casson(tau_y=2.0, mu_p=0.1, m=100.0),
]
IDS = [f"{i}-{m.name}" for i, m in enumerate(CASES)]


def _yield_term(tau_y, m, gd):
    """tau_y (1 - exp(-m gd)) / gd with its limit tau_y m at 0."""
    safe = np.where(gd > 0, gd, 1)
    return np.where(gd > 0, tau_y * -np.expm1(-m * safe) / safe, tau_y * m)


def reference(model, gd):
    """Independent evaluation of each model's formula, in the dtype of ``gd``."""
    p = {k: LD(v) for k, v in model.to_dict().items() if k != "model"}
    one = LD(1)
    if isinstance(model, Newtonian):
        return np.full_like(gd, p["mu"])
    if isinstance(model, CarreauYasuda):
        return p["mu_inf"] + (p["mu0"] - p["mu_inf"]) * (
            one + (p["K"] * gd) ** p["alpha"]
        ) ** ((p["n"] - one) / p["alpha"])
    if isinstance(model, PowerLaw):
        with np.errstate(divide="ignore"):
            bare = p["K"] * gd ** (p["n"] - one)
        return np.clip(bare, p["mu_min"], p["mu_max"])
    if isinstance(model, Cross):
        return p["mu_inf"] + (p["mu0"] - p["mu_inf"]) / (one + (p["K"] * gd) ** p["n"])
    if isinstance(model, Bingham):
        return p["mu_p"] + _yield_term(p["tau_y"], p["m"], gd)
    if isinstance(model, HerschelBulkley):
        return p["K"] * np.maximum(gd, p["gd_min"]) ** (p["n"] - one) + _yield_term(
            p["tau_y"], p["m"], gd
        )
    if isinstance(model, Casson):
        return (np.sqrt(p["mu_p"]) + np.sqrt(_yield_term(p["tau_y"], p["m"], gd))) ** 2
    raise AssertionError(model)


@njit
def _twin_loop(mu_fn, dmu_fn, gd, params, out_mu, out_dmu):
    # lazy signature: the twins are typed as dispatchers and inlined
    for i in range(gd.size):
        out_mu[i] = mu_fn(gd[i], params)
        out_dmu[i] = dmu_fn(gd[i], params)


_F64 = types.float64[::1]


@njit(types.void(MU_FUNCTION_TYPE, _F64, _F64, _F64), parallel=True)
def _parallel_loop(fn, gd, params, out):
    # explicit first-class function type: one compiled kernel for every model
    for i in prange(gd.size):
        out[i] = fn(gd[i], params)


@njit
def _frob_loop(g6, out):
    for i in range(g6.shape[0]):
        out[i] = rh.shear_rate6(g6[i, 0], g6[i, 1], g6[i, 2], g6[i, 3], g6[i, 4], g6[i, 5])


GD_WIDE = np.concatenate([[0.0, 5e-324, 1e-300, 1e-20], np.logspace(-12, 12, 97)])


# ---------------------------------------------------------------- formulas and twins


@pytest.mark.parametrize("model", CASES, ids=IDS)
def test_viscosity_matches_formula(model):
    gd = np.logspace(-6, 6, 121)
    expect = reference(model, gd.astype(LD)).astype(np.float64)
    np.testing.assert_allclose(model.viscosity(gd), expect, rtol=1e-12, atol=0)


@pytest.mark.parametrize("model", CASES, ids=IDS)
def test_derivative_matches_finite_differences(model):
    gd = np.logspace(-4, 6, 61)
    if isinstance(model, PowerLaw):  # stay clear of the clamp kinks
        kinks = [(b / model.K) ** (1 / (model.n - 1)) for b in (model.mu_min, model.mu_max)]
        gd = gd[[all(abs(math.log(g / k)) > 0.02 for k in kinks) for g in gd]]
    x = gd.astype(LD)
    h = x * LD(1e-4)
    f = reference(model, x)
    fd = (reference(model, x + h) - reference(model, x - h)) / (2 * h)
    d = model.dviscosity(gd)
    # 1e-5 relative, plus what rounding in the finite difference itself can reach
    tol = 1e-5 * np.abs(fd) + 100 * EPS_LD * np.abs(f) / h
    assert np.all(np.abs(d - fd) <= tol), (gd[np.abs(d - fd) > tol], d, fd)


@pytest.mark.parametrize("model", CASES, ids=IDS)
def test_twin_matches_numpy(model):
    gd = GD_WIDE.copy()
    mu = np.empty_like(gd)
    dmu = np.empty_like(gd)
    _twin_loop(model.numba_mu, model.numba_dmu, gd, model.params, mu, dmu)
    np.testing.assert_allclose(mu, model.viscosity(gd), rtol=1e-14, atol=0)
    np.testing.assert_allclose(dmu, model.dviscosity(gd), rtol=1e-14, atol=1e-300)
    par = np.empty_like(gd)
    _parallel_loop(model.numba_mu, gd, model.params, par)
    np.testing.assert_allclose(par, mu, rtol=1e-14, atol=0)
    assert model.numba_mu(2.5, model.params) == pytest.approx(float(model.viscosity(2.5)), rel=1e-14)


@pytest.mark.parametrize("model", CASES, ids=IDS)
def test_finite_for_every_shear_rate(model):
    mu = model.viscosity(GD_WIDE)
    dmu = model.dviscosity(GD_WIDE)
    assert np.all(np.isfinite(mu)) and np.all(np.isfinite(dmu))
    assert np.all(mu >= 0)


def test_array_handling():
    gd = np.array([[0.0, 1.0], [2.0, 3.0]])
    assert TABLE3.viscosity(gd).shape == (2, 2)
    assert TABLE3.viscosity(1.0).shape == ()
    np.testing.assert_array_equal(TABLE3.viscosity(gd[:, 1]), TABLE3.viscosity([1.0, 3.0]))
    with pytest.raises(ValueError, match="gamma_dot"):
        TABLE3.viscosity([-1.0])
    assert np.isnan(TABLE3.viscosity(np.nan))
    p = TABLE3.params
    assert p.dtype == np.float64 and p.flags.c_contiguous
    p[0] = 99.0  # a fresh copy each time: the model is unchanged
    assert TABLE3.params[0] == 2.0


# ---------------------------------------------------------------- Carreau-Yasuda limits


def test_carreau_yasuda_newtonian_limits():
    gd = GD_WIDE
    for m in (
        CarreauYasuda(mu0=2.0, mu_inf=0.2, K=1.0, alpha=0.5, n=1.0),
        CarreauYasuda(mu0=2.0, mu_inf=0.2, K=0.0, alpha=0.5, n=-0.5),
    ):
        np.testing.assert_allclose(m.viscosity(gd), 2.0, rtol=1e-15)
        np.testing.assert_array_equal(m.dviscosity(gd), 0.0)


def test_carreau_yasuda_high_shear_gives_mu_inf():
    m = TABLE3
    rel = 1e-3
    # (1 + u)^p <= u^p for p = (n-1)/alpha < 0, so (mu - mu_inf) / mu_inf <= rel as soon as
    # (mu0 - mu_inf) / mu_inf * (K gd)^(n-1) <= rel
    gd_star = (rel * m.mu_inf / (m.mu0 - m.mu_inf)) ** (1.0 / (m.n - 1.0)) / m.K
    gd = np.append(gd_star * np.array([1.0, 10.0, 1e3]), 1e9)
    mu = m.viscosity(gd)
    assert np.all(mu >= m.mu_inf)
    assert np.all((mu - m.mu_inf) / m.mu_inf <= rel)
    assert np.all(np.diff(m.viscosity(np.logspace(-6, 9, 50))) < 0)  # monotone thinning


def test_carreau_yasuda_low_shear_gives_mu0():
    m = TABLE3
    assert float(m.viscosity(0.0)) == m.mu0
    gd = np.logspace(-12, -6, 7)
    # Bernoulli: 0 <= 1 - (1 + u)^p <= -p u for p < 0
    p = (m.n - 1.0) / m.alpha
    bound = (m.mu0 - m.mu_inf) * (-p) * (m.K * gd) ** m.alpha
    dev = m.mu0 - m.viscosity(gd)
    assert np.all(dev >= 0) and np.all(dev <= bound * (1 + 1e-9))


def test_carreau_yasuda_mu0_below_mu_inf_thickens_to_mu_inf():
    m = CarreauYasuda(mu0=0.2, mu_inf=2.0, K=1.0, alpha=0.5, n=-0.5)  # paper row 5b
    mu = m.viscosity(np.logspace(-10, 9, 50))
    assert np.all(np.diff(mu) > 0)
    assert mu[0] == pytest.approx(0.2, rel=1e-2) and mu[-1] == pytest.approx(2.0, rel=1e-3)


def test_derivative_floor_at_zero_shear():
    # alpha < 1: the exact derivative is infinite at 0; dmu is frozen below gd_min
    d0, dmin = TABLE3.dviscosity([0.0, TABLE3.gd_min])
    assert np.isfinite(d0) and d0 == dmin and d0 < 0
    # alpha > 1: the exact derivative vanishes at 0
    smooth = CarreauYasuda(mu0=1.0, mu_inf=0.01, K=0.1, alpha=2.0, n=0.3)
    assert abs(float(smooth.dviscosity(0.0))) < 1e-6
    cross = Cross(mu0=1.0, mu_inf=1e-3, K=10.0, n=0.7)
    assert float(cross.dviscosity(0.0)) == float(cross.dviscosity(cross.gd_min))


# ---------------------------------------------------------------- power law, yield stress


def test_power_law_clamps():
    thin = PowerLaw(K=0.5, n=0.5, mu_min=1e-3, mu_max=1e2)
    assert float(thin.viscosity(0.0)) == 1e2
    assert float(thin.viscosity(1e12)) == 1e-3
    assert float(thin.viscosity(1.0)) == 0.5
    np.testing.assert_array_equal(thin.dviscosity([0.0, 1e-12, 1e12]), 0.0)
    thick = PowerLaw(K=0.5, n=1.6, mu_min=1e-2, mu_max=1e3)
    assert float(thick.viscosity(0.0)) == 1e-2
    assert float(thick.viscosity(1e12)) == 1e3
    np.testing.assert_array_equal(thick.dviscosity([0.0, 1e-12, 1e12]), 0.0)
    linear = PowerLaw(K=0.5, n=1.0, mu_min=1e-2, mu_max=1e3)
    np.testing.assert_array_equal(linear.viscosity([0.0, 1.0, 1e12]), 0.5)


def test_yield_stress_models_at_rest():
    tau_y, mu_p, m = 2.0, 0.1, 100.0
    b = Bingham(tau_y=tau_y, mu_p=mu_p, m=m)
    assert float(b.viscosity(0.0)) == pytest.approx(mu_p + tau_y * m, rel=1e-15)
    assert float(b.dviscosity(0.0)) == pytest.approx(-tau_y * m * m / 2, rel=1e-15)
    c = Casson(tau_y=tau_y, mu_p=mu_p, m=m)
    assert float(c.viscosity(0.0)) == pytest.approx(
        (math.sqrt(mu_p) + math.sqrt(tau_y * m)) ** 2, rel=1e-15
    )
    hb = HerschelBulkley(tau_y=tau_y, K=0.5, n=0.5, m=m)
    assert float(hb.viscosity(0.0)) == pytest.approx(0.5 * 1e-6**-0.5 + tau_y * m, rel=1e-15)
    for model in (b, c, hb):  # continuous at 0
        assert float(model.viscosity(1e-300)) == pytest.approx(float(model.viscosity(0.0)), rel=1e-14)
        assert float(model.dviscosity(1e-300)) == pytest.approx(float(model.dviscosity(0.0)), rel=1e-12)
    assert float(Casson(tau_y=0.0, mu_p=0.1, m=m).dviscosity(0.0)) == 0.0


def test_yield_stress_models_approach_unregularised():
    m = 1e6
    gd = np.logspace(-3, 6, 37)  # m gd >= 1e3: exp(-m gd) vanishes
    tau_y, mu_p, K, n = 2.0, 0.1, 0.5, 0.5
    np.testing.assert_allclose(
        Bingham(tau_y=tau_y, mu_p=mu_p, m=m).viscosity(gd), mu_p + tau_y / gd, rtol=1e-13
    )
    np.testing.assert_allclose(
        HerschelBulkley(tau_y=tau_y, K=K, n=n, m=m).viscosity(gd),
        K * gd ** (n - 1) + tau_y / gd,
        rtol=1e-13,
    )
    np.testing.assert_allclose(
        Casson(tau_y=tau_y, mu_p=mu_p, m=m).viscosity(gd),
        (math.sqrt(mu_p) + np.sqrt(tau_y / gd)) ** 2,
        rtol=1e-13,
    )
    np.testing.assert_allclose(
        Bingham(tau_y=tau_y, mu_p=mu_p, m=m).dviscosity(gd), -tau_y / gd**2, rtol=1e-12
    )


# ---------------------------------------------------------------- registry and errors


@pytest.mark.parametrize("model", CASES, ids=IDS)
def test_registry_round_trip(model):
    d = model.to_dict()
    assert d["model"] == model.name and MODELS[model.name] is type(model)
    again = from_config(d)
    assert again == model and hash(again) == hash(model)
    assert list(d)[1:] == list(type(model).parameters())


def test_registry_contents_and_ints():
    assert set(MODELS) == {
        "newtonian", "carreau_yasuda", "power_law", "cross", "bingham", "herschel_bulkley", "casson",
    }
    m = from_config({"model": "carreau_yasuda", "mu0": 2, "mu_inf": 0.2, "K": 1, "alpha": 0.5, "n": -0.5})
    assert m == TABLE3 and isinstance(m.mu0, float)


_CY = {"model": "carreau_yasuda", "mu0": 2.0, "mu_inf": 0.2, "K": 1.0, "alpha": 0.5, "n": -0.5}


@pytest.mark.parametrize(
    "config, param, allowed",
    [
        ({**_CY, "alpha": 0.0}, "alpha", "(0, inf)"),
        ({**_CY, "mu0": -1.0}, "mu0", "[0, inf)"),
        ({**_CY, "K": -1.0}, "K", "[0, inf)"),
        ({**_CY, "gd_min": 0.0}, "gd_min", "(0, inf)"),
        ({**_CY, "n": float("nan")}, "n", "(-inf, inf)"),
        ({**_CY, "mu_inf": "0.2"}, "mu_inf", "[0, inf)"),
        ({**_CY, "K": True}, "K", "[0, inf)"),
        ({**_CY, "mu_zero": 1.0}, "mu_zero", "mu0, mu_inf, K, alpha, n, gd_min"),
        ({k: v for k, v in _CY.items() if k != "n"}, "n", "(-inf, inf)"),
        ({"model": "carreau"}, "model", "carreau_yasuda"),
        ({"mu": 1.0}, "model", "newtonian"),
        ({"model": "power_law", "K": 1.0, "n": 0.5, "mu_min": 2.0, "mu_max": 1.0}, "mu_min", "mu_max"),
        ({"model": "power_law", "K": 0.0, "n": 0.5, "mu_min": 0.0, "mu_max": 1.0}, "K", "(0, inf)"),
        ({"model": "power_law", "K": 1.0, "n": 0.5, "mu_min": 0.0, "mu_max": math.inf}, "mu_max", "[0, inf)"),
        ({"model": "bingham", "tau_y": 1.0, "mu_p": 0.1, "m": 0.0}, "m", "(0, inf)"),
        ({"model": "herschel_bulkley", "tau_y": 1.0, "K": 0.1, "n": -1.0, "m": 1.0}, "n", "(0, inf)"),
        ({"model": "casson", "tau_y": -1.0, "mu_p": 0.1, "m": 1.0}, "tau_y", "[0, inf)"),
        ({"model": "cross", "mu0": 1.0, "mu_inf": 0.1, "K": 1.0, "n": 0.0}, "n", "(0, inf)"),
        ({"model": "newtonian", "mu": -0.1}, "mu", "[0, inf)"),
    ],
)
def test_bad_config_names_the_parameter(config, param, allowed):
    with pytest.raises(ValueError) as info:
        from_config(config)
    err = info.value
    assert isinstance(err, RheologyConfigError)
    assert err.param == param
    assert f"'{param}'" in str(err) and allowed in str(err)


def test_direct_construction_is_checked():
    with pytest.raises(ValueError, match="'alpha'"):
        CarreauYasuda(mu0=2.0, mu_inf=0.2, K=1.0, alpha=-0.5, n=-0.5)
    CarreauYasuda(mu0=0.2, mu_inf=2.0, K=1.0, alpha=0.5, n=-0.5)  # mu0 < mu_inf is allowed


# ---------------------------------------------------------------- shear rate convention


def test_simple_shear_rate_is_sqrt2_G():
    G = 3.0
    grad_v = np.zeros((3, 3))
    grad_v[0, 1] = G  # v = (G y, 0, 0)
    g6 = rh.strain6_from_velocity_gradient(grad_v)
    np.testing.assert_allclose(g6, [0, 0, 0, G, 0, 0])
    gd = rh.shear_rate_from_strain(g6)
    assert gd == pytest.approx(math.sqrt(2.0) * G, rel=1e-15)
    assert rh.to_conventional_shear_rate(gd) == pytest.approx(G, rel=1e-15)
    assert rh.from_conventional_shear_rate(G) == pytest.approx(gd, rel=1e-15)
    # 2-D gradients get zero z components
    assert rh.shear_rate_from_strain(rh.strain6_from_velocity_gradient(grad_v[:2, :2])) == gd


def test_shear_rate_is_frobenius_norm():
    rng = np.random.default_rng(1)
    L = rng.normal(size=(50, 3, 3))
    full = L + np.swapaxes(L, 1, 2)
    expect = np.sqrt(np.einsum("nij,nij->n", full, full))
    g6 = rh.strain6_from_velocity_gradient(L)
    np.testing.assert_allclose(rh.shear_rate_from_strain(g6), expect, rtol=1e-14)
    out = np.empty(50)
    _frob_loop(np.ascontiguousarray(g6), out)
    np.testing.assert_allclose(out, expect, rtol=1e-14)
    assert rh.frob6(1.0, 2.0, 3.0, 4.0, 5.0, 6.0) == pytest.approx(
        math.sqrt(1 + 4 + 9 + 2 * (16 + 25 + 36)), rel=1e-15
    )
    with pytest.raises(ValueError):
        rh.shear_rate_from_strain(np.zeros((3, 5)))


def test_docstring_examples():
    from rheosph.rheology import base, carreau_yasuda, cross, newtonian, power_law, registry, shear, yield_stress

    for mod in (base, carreau_yasuda, cross, newtonian, power_law, registry, shear, yield_stress):
        result = doctest.testmod(mod)
        assert result.failed == 0, mod.__name__


@njit(cache=False)
def _power_and_pow(x, e, out):
    for i in range(x.size):
        out[i, 0] = power(x[i], e)
        out[i, 1] = x[i] ** e


@pytest.mark.parametrize("e", [0.5, -0.5, 1.0, 2.0, -3.0, 3.5, -4.0, 4.0, 0.0, -1.5, 0.3, -0.7, 4.5, -4.5])
def test_the_models_power_matches_pow_within_a_few_ulps_special_values_included(e):
    """``rheology.base.power`` (products and sqrt for whole and half exponents up to 4,
    ``pow`` otherwise) against ``x ** e`` over 600 decades and at 0, inf and NaN."""
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.random(2000) * 10.0, np.logspace(-300, 300, 601), [0.0, math.inf, math.nan]])
    out = np.empty((x.size, 2))
    _power_and_pow(x, e, out)
    ours, ref = out[:, 0], out[:, 1]
    normal = np.isfinite(ref) & (np.abs(ref) >= np.finfo(float).tiny)
    assert np.all(np.abs(ours[normal] / ref[normal] - 1.0) <= 4 * np.finfo(float).eps)
    special = ~np.isfinite(ref) | (ref == 0.0)  # 0, inf and NaN exactly as pow gives them
    assert np.array_equal(ours[special], ref[special], equal_nan=True)
