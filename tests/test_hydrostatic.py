"""Hydrostatic tank and dam break (issue 2 acceptance tests).

Reference: a fluid of density rho0 at rest under gravity g has p = rho0 g (H - z); the
tank floor carries rho0 g H.
"""

import math

import numpy as np
import pytest

from rheosph import Simulation, load_scene
from rheosph.errors import SimulationError

G = 9.81
RHO0 = 1000.0


def tank(spacing, fluid_top, width, **extra):
    sc = {
        "name": "hydrostatic tank",
        "particles": {"spacing": spacing},
        "material": {"density": RHO0, "viscosity": 0.0},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [width, width, fluid_top]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [width, width, fluid_top + 0.2]}],
        "time": {"mode": "fixed", "dt": 1e-3, "end": 0.5},
    }
    sc.update(extra)
    return load_scene(sc)


#: the 1 m tank of issue 12 (``benchmarks/tank_at_rest.py`` runs it at the issue's sizes):
#: depth [m], width [m]
TANK_H, TANK_W = 1.0, 0.4
#: its fluids: the [material] table of each
TANK_FLUIDS = {
    "water": {"density": RHO0, "viscosity": 1e-6},
    # the paper's Table 3 fluid (kinematic, m^2/s): 2 at rest, 0.2 sheared
    "table3": {"density": RHO0, "viscosity_kind": "kinematic",
               "rheology": {"model": "carreau_yasuda", "mu0": 2.0, "mu_inf": 0.2, "K": 1.0, "alpha": 0.5,
                            "n": -0.5}},
    # a Bingham paste (dynamic, Pa and Pa s): yield stress 15 Pa, plastic viscosity 0.1 Pa s,
    # Papanastasiou regularisation m = 100 s (1.5e3 Pa s below the yield)
    "bingham": {"density": RHO0, "viscosity_kind": "dynamic",
                "rheology": {"model": "bingham", "tau_y": 15.0, "mu_p": 0.1, "m": 100.0}},
}
#: the density solve's settings under which a viscous fluid at rest stays at rest
#: (docs/method.md, "Viscous fluids at rest")
AT_REST = {"pressure.warm_start": True, "pressure.warm_start_factor": 0.9, "pressure.eta": 1e-4,
           "pressure.divergence_eta": 1e-3}


def tank_interior(x, h):
    """Mask of the particles at ``x`` [m] of the tank of ``tank_at_rest_scene`` that lie more
    than ``h`` [m] from its side walls, its floor and the fluid's top."""
    top = x[:, 2].max()
    return np.all((x[:, :2] > h) & (x[:, :2] < TANK_W - h), axis=1) & (x[:, 2] > h) & (x[:, 2] < top - h)


def tank_at_rest_scene(layers, fluid="water", overrides=None):
    """The 1 m tank at ``layers`` layers, held for 20 sqrt(H/g), at the defaults."""
    return load_scene({
        "name": "tank at rest",
        "particles": {"spacing": TANK_H / layers},
        "material": TANK_FLUIDS[fluid],
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [TANK_W, TANK_W, TANK_H]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [TANK_W, TANK_W, TANK_H + 0.2]}],
        "time": {"end": 20 * math.sqrt(TANK_H / G)},
    }, overrides=overrides)


def floor_pressure(sim, width):
    """Mean pressure [Pa] of the wall particles of the tank floor's first layer (their
    centres are half a spacing below the floor, at depth H + spacing / 2)."""
    xb = sim.boundary.x
    floor = (xb[:, 2] < 0) & (xb[:, 2] > -sim.spacing) & np.all((xb[:, :2] > 0) & (xb[:, :2] < width), axis=1)
    return sim.boundary.p[floor].mean()


def test_converged_projection_gives_hydrostatic_pressure():
    """One projection from rest, converged tightly: p follows rho0 g (H - z) down the column
    and gravity's velocity increment is removed."""
    s, H, L = 0.025, 0.4, 0.25
    sim = Simulation(tank(s, H, L, pressure={"eta": 1e-8, "max_iterations": 5000}))
    st = sim.step()
    assert st.density_error_avg <= 1e-8
    p = sim.particles
    x0 = p.x - sim.stats[-1].dt * p.v  # positions at the start of the step
    centre = np.all(np.abs(x0[:, :2] - L / 2) < 0.06, axis=1)
    z = x0[centre, 2]
    exact = RHO0 * G * (H - z)
    err = np.abs(p.p[centre] - exact) / (RHO0 * G * H)
    assert err.max() < 0.05
    assert np.abs(p.v).max() < 0.05 * G * st.dt
    assert floor_pressure(sim, L) == pytest.approx(RHO0 * G * (H + s / 2), rel=0.05)


@pytest.mark.slow
def test_hydrostatic_tank_settles():
    """10,000 particles at rest in a tank: after 0.3 s the density error, the floor pressure
    and the speeds are within the issue's bounds. The fluid is a syrup (nu = 0.01 m^2/s)
    so that the velocity noise of the start (a cubic lattice rearranging under pressure)
    is damped."""
    s, H, L = 0.02, 0.5, 0.4
    sim = Simulation(tank(s, H, L, material={"density": RHO0, "viscosity": 0.01},
                          time={"mode": "adaptive", "dt": 1e-3, "dt_max": 2e-3, "end": 0.3},
                          pressure={"eta": 1e-4}))
    assert 9000 <= sim.particles.n <= 11000
    # the settled column still breathes (a vertical mode of a few percent of the floor
    # pressure, period ~0.06 s): compare the floor pressure averaged over the last 0.1 s
    sim.run(0.2)
    floor = []
    sim.run(callbacks=[lambda sim, st: floor.append(floor_pressure(sim, L))])
    p = sim.particles
    assert (p.rho.max() - RHO0) / RHO0 < 0.01
    assert np.mean(floor) == pytest.approx(RHO0 * G * (H + s / 2), rel=0.05)
    assert np.linalg.norm(p.v, axis=1).max() < 1e-2
    assert all(st.density_error_avg <= 1e-4 for st in sim.stats)


@pytest.mark.slow
def test_dam_break_stays_in_container():
    """The default dam break, 1 s: every particle stays in the tank at every step and the
    average density error is below eta at every step."""
    scene = load_scene("default", overrides=["time.end=1.0"])
    box = scene.boundary[0]
    lo, hi = np.array(box.min), np.array(box.max)
    outside = []

    def check(sim, st):
        x = sim.particles.x
        outside.append(int(np.sum(np.any((x < lo) | (x > hi), axis=1))))

    sim = Simulation(scene)
    sim.run(callbacks=[check])
    assert sim.time == pytest.approx(1.0)
    assert max(outside) == 0
    eta = scene.pressure.eta
    assert max(st.density_error_avg for st in sim.stats) <= eta


def test_divergence_minimum_is_its_own_setting():
    """pressure.divergence_min_iterations bounds the divergence solve only: with 1 (as in
    SPlisHSPlasH) a tank at rest needs a single divergence update on some steps, while the
    density solve keeps its own minimum of 2; unset, both solves make at least 2."""
    s, H, L = 0.04, 0.3, 0.24
    runs = {}
    for key, extra in (("default", {}), ("one", {"divergence_min_iterations": 1})):
        sim = Simulation(tank(s, H, L, time={"mode": "fixed", "dt": 2e-3, "end": 0.1}, pressure=extra))
        sim.run()
        runs[key] = sim.stats
    assert min(st.divergence_iterations for st in runs["default"]) >= 2
    assert min(st.divergence_iterations for st in runs["one"]) == 1
    assert min(st.pressure_iterations for st in runs["one"]) >= 2


def test_divergence_tolerance_is_its_own_setting():
    """pressure.divergence_eta stops the divergence solve only: in a small dam break at
    eta = 1e-4 the divergence solve needs more updates than at divergence_eta = 1e-3, while
    the density solve keeps eta = 1e-4 on every step either way."""
    runs = {}
    for key, extra in (("unset", {}), ("loose", {"divergence_eta": 1e-3})):
        sim = Simulation(load_scene({
            "particles": {"spacing": 0.02},
            "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [0.12, 0.12, 0.24]}],
            "boundary": [{"type": "box", "min": [0, 0, 0], "max": [0.48, 0.12, 0.4]}],
            "pressure": {"eta": 1e-4, **extra},
            "time": {"mode": "fixed", "dt": 2e-3, "end": 0.1}}))
        sim.run()
        runs[key] = sim.stats
        assert all(st.density_error_avg <= 1e-4 for st in sim.stats)
    div = {k: sum(st.divergence_iterations for st in v) for k, v in runs.items()}
    assert div["loose"] < 0.8 * div["unset"], div


def deep_tank(layers_deep, spacing, end, **time):
    """A closed, narrow tank (10 x 6 layers) of water ``layers_deep`` layers deep, at rest."""
    w, d, h = 10 * spacing, 6 * spacing, layers_deep * spacing
    return load_scene({
        "name": "deep tank",
        "particles": {"spacing": spacing},
        "material": {"density": 1000.0, "viscosity": 1e-6},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [w, d, h]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [w, d, h + 0.1]}],
        "time": {"end": end, **time},
    })


@pytest.mark.slow
def test_deep_water_column_at_rest_survives_at_the_default_step():
    """Water 50 layers deep (0.5 m at 1 cm) held at rest. Without the pressure CFL limit the
    adaptive step stays at dt_max = 5 ms, the lattice modes of the loaded column grow faster
    than the step resolves and the run fails within 0.1 s (density over 30 % above rest; the
    same tank at 80 layers failed in 7 steps, and SPlisHSPlasH's DFSPH blew up on it too).
    With the default pressure_cfl = 0.4 it runs, with the velocity noise of a shallower tank."""
    g, depth = 9.81, 0.5
    sim = Simulation(deep_tank(50, 0.01, 0.2))
    sim.step()  # the first step is time.dt = 1 ms
    assert sim.dt == pytest.approx(0.4 * 0.01 / math.sqrt(g * depth), rel=0.05)
    sim.run()
    assert sim.time == pytest.approx(0.2)
    assert np.linalg.norm(sim.particles.v, axis=1).max() < 0.25 * math.sqrt(g * depth)
    off = Simulation(deep_tank(50, 0.01, 0.2, pressure_cfl=0.0))
    with pytest.raises(SimulationError):
        off.run()


@pytest.mark.slow
@pytest.mark.parametrize("fluid", ["table3", "bingham"])
def test_viscous_fluid_in_a_tank_stays_at_rest(fluid):
    """The 1 m tank at 20 layers with the Table 3 fluid and with a Bingham paste, held for
    20 sqrt(H/g) under ``AT_REST`` (warm-started density solve, eta = 1e-4, the divergence
    solve at 1e-3): after the first 5 sqrt(H/g) max |v| stays below 1e-3 sqrt(gH) (measured
    about 1e-4) and the kinetic energy does not grow (mean over the last sqrt(H/g) against
    the first after 5 sqrt(H/g)); the Table 3 tank's interior pressure rises at rho0 g within
    2 %. That slope depends on the realization: starts perturbed by 1 nm gave means of
    1.0074-1.0124 (the code before the shear rate moved to the step's start, three seeds; 1.0039
    unperturbed) and 1.0085-1.0136 (after, three seeds; 1.0097 unperturbed), so a 1 % bound
    was met or missed by the last bits of the start.
    At the defaults (eta = 1e-3, cold solve) the Table 3 tank keeps 1.6e-3 sqrt(gH): each
    step's solve rebuilds the pressure from zero and leaves a compression of order eta,
    which a change of dt turns into a velocity kick."""
    sim = Simulation(tank_at_rest_scene(20, fluid, AT_REST))
    t5, window = 5 * math.sqrt(TANK_H / G), math.sqrt(TANK_H / G)
    after, slopes = [], []

    def watch(sim, st):
        if sim.time < t5:
            return
        x, p = sim.particles.x, sim.particles.p
        after.append((sim.time, st.kinetic_energy, float(np.linalg.norm(sim.particles.v, axis=1).max())))
        if len(sim.stats) % 20 == 0 and st.dt >= 0.99 * sim.stats[-2].dt:  # full steps only
            inner = tank_interior(x, sim.h)
            slopes.append(-np.polyfit(x[inner, 2], p[inner], 1)[0] / (RHO0 * G))

    sim.run(callbacks=[watch])
    t, ke, vmax = np.array(after).T
    assert vmax.max() <= 1e-3 * math.sqrt(G * TANK_H)
    assert ke[t >= t[-1] - window].mean() <= 1.5 * ke[t <= t[0] + window].mean()
    if fluid == "table3":
        # the interior pressure rises at rho0 g: the multiplier alone (without the lattice's
        # gradient normalisation, sph.lattice_gradient_scale) rose at 0.984 rho0 g (measured)
        assert abs(np.mean(slopes) - 1.0) < 0.02, np.mean(slopes)


def test_a_run_ends_on_two_even_steps_rather_than_a_sliver():
    """Adaptive stepping: with between one and two steps left, the run takes two equal ones
    (a sliver of a step gives the density solve a kick of order eta spacing / dt)."""
    sim = Simulation(tank(0.05, 0.3, 0.25, time={"mode": "adaptive", "dt": 1e-3, "dt_max": 1e-3, "end": 1.0}))
    sim.run(until=0.01)
    n, dt = len(sim.stats), sim.dt
    end = sim.time + 1.3 * dt
    sim.run(until=end)
    assert sim.time == pytest.approx(end, abs=1e-12)
    steps = [st.dt for st in sim.stats[n:]]
    assert len(steps) == 2 and steps[0] == pytest.approx(0.65 * dt) and steps[1] == pytest.approx(0.65 * dt)
