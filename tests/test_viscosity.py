"""Channel flows against analytical and semi-analytical references, start-up Poiseuille
flow against its series solution, and the implicit solver's stability at large steps.

The channel is periodic in x and y, with walls at z = 0 and z = H, driven by a body
acceleration g along x. In steady state the shear stress is rho g (H/2 - z); for a
generalised Newtonian fluid with kinematic viscosity nu(gamma_dot) the reference solves
nu(sqrt(2) |u'|) u' = g (H/2 - z) for u'(z) (rheosph's shear rate is the Frobenius norm of
grad v + grad v^T, sqrt(2) |u'| in simple shear) and integrates u from the wall.
"""

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import brentq

from rheosph import Simulation, SimulationError, load_scene
from rheosph.rheology import from_config

H = 0.1  # channel height [m]


def channel(n_layers, rheology, g, end, dt=1e-3, method="auto", nu=None, overrides=()):
    """A body-force channel; ``nu`` [m^2/s] instead of ``rheology``: a Newtonian fluid given by
    ``material.viscosity`` at the default (adaptive) time stepping; ``overrides``: ``--set``
    style "key=value" strings."""
    s = H / n_layers
    L = 8 * s
    time = {"mode": "fixed", "dt": dt, "end": end} if nu is None else {"end": end}
    return load_scene({
        "particles": {"spacing": s},
        "material": {"rheology": rheology} if nu is None else {"viscosity": nu},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [L, L, H]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [L, L, H], "open_top": False}],
        "domain": {"min": [0, 0, -4 * s], "max": [L, L, H + 4 * s], "periodic": [True, True, False]},
        "forces": {"gravity": [0, 0, 0], "body_acceleration": [g, 0, 0]},
        "time": time,
        "viscosity": {"method": method},
    }, overrides=list(overrides))


def layer_profile(sim):
    """(layer centres z, mean u_x per layer) of a channel run."""
    s = sim.spacing
    z = sim.particles.x[:, 2]
    k = np.floor(z / s).astype(int)
    layers = np.unique(k)
    return (layers + 0.5) * s, np.array([sim.particles.v[k == q, 0].mean() for q in layers])


def steady_reference(rheology, g, z):
    model = from_config(rheology)

    def dudz(zz):
        tau = g * (H / 2 - zz)
        if tau == 0.0:
            return 0.0
        f = lambda q: model.viscosity(np.array([math.sqrt(2.0) * abs(q)]))[0] * q - tau  # noqa: E731
        return brentq(f, 0.0, 1e6, xtol=1e-15) if tau > 0 else brentq(f, -1e6, 0.0, xtol=1e-15)

    zf = np.linspace(0.0, H, 4001)
    uf = cumulative_trapezoid([dudz(q) for q in zf], zf, initial=0.0)
    return np.interp(z, zf, uf)


CASES = {
    "newtonian": ({"model": "newtonian", "mu": 1.0}, 8.0, 0.1),
    "power_law": ({"model": "power_law", "K": 0.5, "n": 0.5, "mu_min": 1e-3, "mu_max": 50.0}, 20.0, 0.4),
    "carreau_yasuda": ({"model": "carreau_yasuda", "mu0": 2.0, "mu_inf": 0.2, "K": 1.0, "alpha": 0.5, "n": -0.5},
                       50.0, 0.4),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_steady_channel_flow_matches_reference(name):
    rheology, g, end = CASES[name]
    sim = Simulation(channel(10, rheology, g, end))
    sim.run()
    z, u = layer_profile(sim)
    ref = steady_reference(rheology, g, z)
    err = np.sqrt(np.mean((u - ref) ** 2)) / ref.max()
    assert err < 0.05
    assert all(st.viscosity_iterations > 0 for st in sim.stats)


def test_builtin_channel_scene_is_the_carreau_yasuda_channel_checked_above():
    """``load_scene("channel")`` (the built-in scene, and the kernel list of the periodic
    implicit profile, ``rheosph.warmup``) is the 10-layer Carreau-Yasuda channel of
    ``test_steady_channel_flow_matches_reference``, but for its name and output."""
    rheology, g, end = CASES["carreau_yasuda"]
    builtin, ref = load_scene("channel").model_dump(), channel(10, rheology, g, end).model_dump()
    for key in ref:
        if key not in ("name", "output"):
            assert builtin[key] == ref[key], key


@pytest.mark.slow
@pytest.mark.parametrize("name", ["power_law", "carreau_yasuda"])
def test_shear_thinning_channel_converges_to_one_percent(name):
    """Power law (n = 0.5) and the Table 3 Carreau-Yasuda fluid at 20 and 40 layers, default
    settings: the largest error of the layer-mean velocity falls with the spacing and is
    within 1 % of u_max at 40 layers (measured 0.78 / 0.34 % and 0.52 / 0.43 %). With mu from
    the plain SPH gradient of v** and the lattice normalisation it was 4.5 / 8.3 % and
    1.6 / 1.8 % (docs/method.md)."""
    rheology, g, end = CASES[name]
    errs = []
    for n in (20, 40):
        sim = Simulation(channel(n, rheology, g, end))
        sim.run()
        z, u = layer_profile(sim)
        ref = steady_reference(rheology, g, z)
        errs.append(float(np.abs(u - ref).max() / ref.max()))
    assert errs[1] < errs[0]
    assert errs[1] < 0.01


@pytest.mark.slow
def test_newtonian_channel_converges_with_resolution():
    rheology, g, end = CASES["newtonian"]
    errs = []
    for n in (5, 10, 20):
        sim = Simulation(channel(n, rheology, g, end))
        sim.run()
        z, u = layer_profile(sim)
        ref = steady_reference(rheology, g, z)
        errs.append(np.sqrt(np.mean((u - ref) ** 2)) / ref.max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.01
    assert math.log(errs[0] / errs[2], 4) > 1.0  # observed order > 1


def test_newtonian_channel_from_material_viscosity_runs_implicit_and_converges():
    """A Newtonian fluid given by ``material.viscosity`` (no rheology block) at the default
    settings: ``viscosity.method = "auto"`` takes the implicit solve (the explicit limit would
    cut the step), and the steady profile matches the parabola within 1 % of u_max at 20 layers,
    converging at second order (the pair Laplacian is normalised on the lattice)."""
    nu, g = 1.0, 8.0
    worst = []
    for n in (10, 20, 40):
        sim = Simulation(channel(n, None, g, 0.05, nu=nu))
        assert sim.implicit_viscosity
        sim.run()
        z, u = layer_profile(sim)
        ref = g / (2 * nu) * z * (H - z)
        worst.append(np.abs(u - ref).max() / (g * H**2 / (8 * nu)))
    assert worst[1] <= 0.01
    assert worst[0] > worst[1] > worst[2]
    assert math.log(worst[0] / worst[2], 4) > 1.5


def test_explicit_viscous_step_is_stable_at_its_own_step():
    """viscosity.method = "explicit" with a viscous Newtonian fluid: the automatic step is cut
    to the explicit limit (0.025 rho0 h^2 / mu), and at that step the start-up flow is stable and
    follows the series solution (at 0.1 rho0 h^2 / mu this channel failed at step 57 with the
    density 43 % above rest)."""
    nu, g = 1.0, 8.0
    sim = Simulation(channel(20, None, g, 1e-3, method="explicit", nu=nu))
    assert not sim.implicit_viscosity and sim.dt == pytest.approx(0.025 * (2 * H / 20) ** 2 / nu)
    sim.run()
    z, u = layer_profile(sim)
    peak = g * H**2 / (8 * nu)
    assert np.abs(u - startup_series(z, sim.time, g, nu)).max() < 0.02 * peak


def startup_series(z, t, g, nu, terms=200):
    """Plane Poiseuille flow started from rest (Morris, Fox & Zhu 1997, Eq. 22), walls at 0 and H."""
    u = g / (2 * nu) * z * (H - z)
    for k in range(terms):
        n = 2 * k + 1
        u -= 4 * g * H**2 / (nu * math.pi**3 * n**3) * np.sin(n * math.pi * z / H) \
            * math.exp(-(n * math.pi) ** 2 * nu * t / H**2)
    return u


def test_startup_poiseuille_matches_series_solution():
    g, nu = 8.0, 1.0
    sim = Simulation(channel(10, {"model": "newtonian", "mu": nu}, g, 0.02, dt=2e-4))
    peak = g * H**2 / (8 * nu)
    for t in (0.002, 0.005, 0.02):
        sim.run(until=t)
        z, u = layer_profile(sim)
        err = np.sqrt(np.mean((u - startup_series(z, t, g, nu)) ** 2)) / peak
        assert err < 0.05, (t, err)


def viscous_column(method, dt, end):
    solver = "explicit" if method == "explicit" else "implicit"
    return load_scene({
        "solver": solver,
        "particles": {"spacing": 0.05},
        "material": {"viscosity": 2.0, "rheology": {"model": "newtonian", "mu": 2.0}},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.4, 1.2]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [1.6, 0.4, 1.4], "open_top": False}],
        "time": {"mode": "fixed", "dt": dt, "end": end},
        "viscosity": {"method": method},
    })


@pytest.mark.slow
def test_implicit_is_stable_where_explicit_blows_up():
    """A tall column of nu = 2 m^2/s at dt = 3e-4 s (the paper's Fig. 4c/4d step): the explicit step is above its
    viscous limit and is detected unstable; the
    implicit solve runs. At a step below the limit the explicit run agrees with it."""
    with pytest.raises(SimulationError) as info:
        Simulation(viscous_column("explicit", 3e-4, 0.2)).run()
    assert "density" in info.value.cause or "particle" in info.value.cause or "NaN" in info.value.cause
    implicit = Simulation(viscous_column("implicit", 3e-4, 0.1))
    implicit.run()
    assert np.isfinite(implicit.particles.v).all()
    explicit = Simulation(viscous_column("explicit", 1e-4, 0.1))
    explicit.run()
    vi = np.linalg.norm(implicit.particles.v, axis=1)
    ve = np.linalg.norm(explicit.particles.v, axis=1)
    assert abs(vi.mean() - ve.mean()) < 0.1 * ve.mean()
    zi, ze = implicit.particles.x[:, 2], explicit.particles.x[:, 2]
    assert abs(zi.mean() - ze.mean()) < 0.01 * ze.mean()


def test_newtonian_shear_rate_is_computed_for_the_steps_that_are_read():
    """Explicit Newtonian water: the shear rate feeds nothing in the step, so a run computes
    it only after steps some callback wants to read (and after the last one). Where it is
    computed it equals that of a run that computes it every step; the motion is the same."""

    class Every:  # no wants_fields: read after every step
        def __init__(self):
            self.seen = []

        def __call__(self, sim, st):
            self.seen.append(sim.particles.gamma_dot.copy())

    class Sometimes(Every):
        def wants_fields(self, t):
            return len(self.seen) % 4 == 3

    overrides = ["particles.spacing=0.04", "time.mode=fixed", "time.dt=0.002", "time.end=0.1"]
    every, sometimes = Every(), Sometimes()
    a = Simulation(load_scene("default", overrides=overrides)).run(callbacks=[every])
    b = Simulation(load_scene("default", overrides=overrides)).run(callbacks=[sometimes])
    assert not a.implicit_viscosity and a.particles.n == 1000
    np.testing.assert_array_equal(a.particles.x, b.particles.x)
    n = len(every.seen)
    assert n == 50 and np.abs(every.seen[10]).max() > 0.5
    for k in range(n):
        if k % 4 == 3 or k == n - 1:
            np.testing.assert_array_equal(sometimes.seen[k], every.seen[k])
        else:  # not computed: still the value of an earlier step
            assert not np.array_equal(sometimes.seen[k], every.seen[k])


def _start_up_reference(rheology, g, times, n_cells=200):
    """Centreline-resolved 1-D start-up of the body-force channel from rest: method of lines on
    cell centres (finite-volume fluxes nu(sqrt(2) |u_z|) u_z at the faces, no-slip by ghost
    cells), integrated with scipy's stiff BDF. Returns (z, u[z, time])."""
    from scipy.integrate import solve_ivp

    model = from_config(rheology)
    dz = H / n_cells
    z = (np.arange(n_cells) + 0.5) * dz

    def rhs(t, u):
        ue = np.concatenate([[-u[0]], u, [-u[-1]]])
        du = np.diff(ue) / dz
        return g + np.diff(model.viscosity(math.sqrt(2.0) * np.abs(du)) * du) / dz

    sol = solve_ivp(rhs, (0.0, times[-1]), np.zeros(n_cells), method="BDF", t_eval=times, rtol=1e-8, atol=1e-10)
    assert sol.success
    return z, sol.y


@pytest.mark.slow
def test_carreau_yasuda_channel_start_up_matches_a_transient_reference():
    """The Table 3 fluid's channel from rest at 20 layers, dt = 1e-4 s (the start-up time
    H^2 / (pi^2 nu0) is 5e-4 s): the centreline velocity (the two middle layers) is within 2 %
    of the steady u_max of the 1-D reference at every sampled time (measured: at most 1.1 %)."""
    rheology, g, _ = CASES["carreau_yasuda"]
    times = [0.002, 0.005, 0.01, 0.02, 0.035, 0.05]
    zr, ur = _start_up_reference(rheology, g, times)
    sim = Simulation(channel(20, rheology, g, times[-1], dt=1e-4))
    u_max = steady_reference(rheology, g, np.array([H / 2]))[0]
    errors = []

    def sample(s, st):
        for k, t in enumerate(times):
            if abs(s.time - t) < 1e-9:
                z, u = layer_profile(s)
                middle = np.abs(z - H / 2) < s.spacing
                errors.append(abs(u[middle].mean() - np.interp(z[middle], zr, ur[:, k]).mean()) / u_max)

    sim.run(callbacks=[sample])
    assert len(errors) == len(times)
    assert max(errors) < 0.02


def test_implicit_solve_does_not_iterate_on_a_correction_at_rounding_level(monkeypatch):
    """The paper's column in free fall: the viscous correction is about 1e-14 |v**| (the
    velocities' rounding), and the solve stops at ROUNDOFF_FLOOR |b| instead of shrinking it
    by viscosity.tolerance (5 CG iterations a step before, measured). The velocities agree
    with the floorless solve's to 1e-10 of the speed."""
    from rheosph.viscosity import implicit

    def fall(floor):
        monkeypatch.setattr(implicit, "ROUNDOFF_FLOOR", floor)
        sim = Simulation(load_scene("paper/water-column-implicit"), threads=1)
        sim.run(max_steps=30)
        return sim.particles.v.copy(), np.mean([st.viscosity_iterations for st in sim.stats])

    v_floor, its_floor = fall(implicit.ROUNDOFF_FLOOR)
    v_exact, its_exact = fall(0.0)
    assert its_exact >= 3 and its_floor <= 1.0
    speed = np.abs(v_exact).max()
    assert speed > 0.05 and np.abs(v_floor - v_exact).max() <= 1e-10 * speed
