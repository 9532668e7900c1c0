"""Plane Couette flow between a fixed floor and a lid sliding along itself (moving walls,
``[[boundary]] velocity``), with the Table 3 Carreau-Yasuda fluid.

In steady state the shear stress is uniform, so for any generalized-Newtonian fluid the
profile is linear, u = U z / H, the shear rate is sqrt(2) U / H (rheosph's convention) and
the wall shear stress is rho nu(sqrt(2) U / H) U / H. The wall shear stress is measured as
the viscous force of the walls on the fluid per unit area (the wall terms of the operator,
summed over the fluid particles), on each wall.
"""

import math

import numpy as np
import pytest

from rheosph import Simulation, load_scene
from rheosph.rheology import from_config
from rheosph.rheometer import Cell, couette_scene
from rheosph.sph import laplacian_viscous_accel
from rheosph.sph.viscous import laplacian_local_scale
from test_viscosity import CASES, layer_profile

H = 0.1  # gap [m]
U = 1.0  # lid speed [m/s]


def couette(n_layers, end=0.3):
    s = H / n_layers
    L = 8 * s
    return load_scene({
        "particles": {"spacing": s},
        "material": {"rheology": CASES["carreau_yasuda"][0]},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [L, L, H]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [L, L, H], "faces": ["-z"]},
                     {"type": "box", "min": [0, 0, 0], "max": [L, L, H], "faces": ["+z"], "velocity": [U, 0, 0]}],
        "domain": {"min": [0, 0, -4 * s], "max": [L, L, H + 4 * s], "periodic": [True, True, False]},
        "forces": {"gravity": [0, 0, 0]},
        "time": {"mode": "fixed", "dt": 1e-3, "end": end},
    })


def wall_shear_stresses(sim):
    """(lid, floor) shear stress [Pa]: the walls' viscous force on the fluid along x per unit area."""
    d = sim._stepper.discretise(sim.particles)
    p = sim.particles
    acc = np.zeros_like(p.x)
    no_pairs = np.zeros(d.n + 1, dtype=d.ff_start.dtype)  # the wall terms alone
    visc = sim._stepper.viscosity
    laplacian_viscous_accel(d.x, p.v, p.rho, p.mu, d.xb, d.vb, d.wb, no_pairs, d.ff_idx[:0], d.ff_f[:0], d.fb_start,
                            d.fb_idx, d.fb_f, d.m, d.psi_b, 1.0, d.h, d.period, acc, visc._scale, visc.wall_face)
    area = (8 * sim.spacing) ** 2
    top = p.x[:, 2] > H / 2
    return sim.mass * acc[top, 0].sum() / area, -sim.mass * acc[~top, 0].sum() / area


@pytest.mark.slow
def test_plane_couette_wall_shear_stress_of_a_carreau_yasuda_fluid():
    sim = Simulation(couette(10))
    assert np.allclose(sim.boundary.v[sim.boundary.x[:, 2] > H], [U, 0, 0])
    assert np.allclose(sim.boundary.v[sim.boundary.x[:, 2] < 0], 0.0)
    sim.run()
    z, u = layer_profile(sim)
    assert np.abs(u - U * z / H).max() < 0.01 * U
    rate = math.sqrt(2.0) * U / H
    tau = 1000.0 * from_config(CASES["carreau_yasuda"][0]).viscosity(np.array([rate]))[0] * U / H
    lid, floor = wall_shear_stresses(sim)
    print(f"wall shear stress: lid {lid:.1f} Pa, floor {floor:.1f} Pa, mu(gamma) gamma / sqrt(2) {tau:.1f} Pa")
    assert abs(lid / tau - 1.0) < 0.02
    assert abs(floor / tau - 1.0) < 0.02
    assert np.abs(sim.particles.gamma_dot / rate - 1.0).max() < 0.02


def test_annulus_fluid_block_fills_the_gap():
    """``shape = "cylinder"`` with an inner radius: every particle in the gap, as many as the
    annulus volume over spacing^3 (within 3 %)."""
    from rheosph.scene.build import build_particles

    s, r1, r2, h = 0.005, 0.05, 0.1, 0.03
    scene = load_scene({"particles": {"spacing": s},
                        "fluid": [{"shape": "cylinder", "center": [0, 0, 0], "radius": r2, "inner_radius": r1,
                                   "height": h}]})
    x = build_particles(scene).fluid_x
    r = np.hypot(x[:, 0], x[:, 1])
    assert r.min() >= r1 and r.max() <= r2 and x[:, 2].min() > 0 and x[:, 2].max() < h
    assert abs(len(x) / (math.pi * (r2**2 - r1**2) * h / s**3) - 1.0) < 0.03


def test_ring_packed_gap_and_cylinder_walls():
    """``packing = "rings"`` fills the annulus to its volume over spacing^3 (within 1 %) on
    rings half a spacing inside each face; ``type = "cylinder"`` walls continue those rings
    behind the faces, so that every fluid particle starts within 1 % of rho0 (the lattice cut
    to the gap with sampled tube meshes: 0.77-1.06 rho0)."""
    from rheosph.scene.build import build_particles
    s, r1, r2, h = 0.005, 0.05, 0.1, 0.03
    scene = load_scene({
        "particles": {"spacing": s},
        "fluid": [{"shape": "cylinder", "center": [0, 0, 0], "radius": r2, "inner_radius": r1, "height": h,
                   "packing": "rings"}],
        "boundary": [{"type": "cylinder", "center": [0, 0, 0], "radius": r1, "height": h, "fluid": "outside"},
                     {"type": "cylinder", "center": [0, 0, 0], "radius": r2, "height": h, "fluid": "inside"}],
        "domain": {"min": [-0.12, -0.12, 0], "max": [0.12, 0.12, h], "periodic": [False, False, True]},
        "forces": {"gravity": [0, 0, 0]}})
    init = build_particles(scene)
    r = np.hypot(init.fluid_x[:, 0], init.fluid_x[:, 1])
    assert np.allclose(np.unique(np.round(r, 9)), r1 + (np.arange(10) + 0.5) * s)
    assert abs(len(r) / (math.pi * (r2**2 - r1**2) * h / s**3) - 1.0) < 0.01
    rb = np.unique(np.round(np.hypot(init.boundary_x[:, 0], init.boundary_x[:, 1]), 9))
    assert np.allclose(rb, [r1 - 1.5 * s, r1 - 0.5 * s, r2 + 0.5 * s, r2 + 1.5 * s])
    sim = Simulation(scene)
    sim._stepper.discretise(sim.particles)
    rho = sim.particles.rho / sim.rho0
    assert rho.min() > 0.99 and rho.max() < 1.01
    # the mass is refitted so that the median particle starts at rho0: a full, closed gap
    # cannot shed the rings' small excess, and the density solve then never converged
    assert abs(np.median(rho) - 1.0) < 1e-12
    assert abs(sim.mass / (sim.rho0 * s**3) - 1.0) < 0.02
    for _ in range(3):
        st = sim.step()
        assert st.pressure_converged and st.pressure_iterations < 25  # the cap is 100


def test_cylinder_wall_must_be_upright():
    from rheosph.errors import SceneError
    with pytest.raises(SceneError, match="axis"):
        load_scene({"fluid": [{"shape": "box", "min": [0, 0, 0], "max": [0.1, 0.1, 0.1]}],
                    "boundary": [{"type": "cylinder", "radius": 0.2, "height": 0.1, "axis": [1, 0, 0]}]})


# --------------------------------------------------------------------------------------
# circular Couette: rotating inner cylinder, fixed outer cylinder (sampled tube meshes)
# --------------------------------------------------------------------------------------

R1, R2, OMEGA = 0.05, 0.1, 10.0  # radii [m], inner cylinder's rotation rate [rad/s]


def _tube(path, r, height, sections=720):
    """An open tube mesh (OBJ) of radius r [m] from z = 0 to ``height``."""
    th = np.linspace(0.0, 2.0 * np.pi, sections, endpoint=False)
    v = [(r * math.cos(t), r * math.sin(t), z) for z in (0.0, height) for t in th]
    f = []
    for k in range(sections):
        a, b = k + 1, (k + 1) % sections + 1
        f += [(a, b, b + sections), (a, b + sections, a + sections)]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in v) + "".join(f"f {a} {b} {c}\n" for a, b, c in f))


def circular_couette(tmp_path, n_layers, material, geometry="rings", dt=5e-4, **viscosity):
    """The gap R1..R2 with ``n_layers`` spacings, periodic along the axis (6 spacings), two wall
    layers per cylinder, the inner one turning at OMEGA, no gravity, to 0.1 s. ``geometry =
    "rings"``: the virtual rheometer's cell (``rheosph.rheometer.couette_scene``: the fluid
    packed on rings and ``type = "cylinder"`` walls on the same rings); ``"mesh"``: the fluid
    cut from the cubic lattice and the walls sampled from tube meshes at (k + 1/2) spacing
    behind the faces."""
    s = (R2 - R1) / n_layers
    lz = 6 * s
    if geometry == "rings":
        cell = Cell(target_rate=0.0, r1=R1, r2=R2, omega=OMEGA, spacing=s, length=lz, dt=dt, end=0.1)
        return couette_scene(material, cell, viscosity)
    fluid = {"shape": "cylinder", "center": [0, 0, 0], "radius": R2 - 0.4 * s, "inner_radius": R1 + 0.4 * s,
             "height": lz}
    bnd = []
    for k in range(2):
        for name, r, w in (("in", R1 - (k + 0.5) * s, OMEGA), ("out", R2 + (k + 0.5) * s, 0.0)):
            p = tmp_path / f"{name}{k}.obj"
            _tube(p, r, lz)
            bnd.append({"type": "mesh", "path": str(p), "closed": False, "angular_velocity": w})
    L = R2 + 4 * s
    return load_scene({
        "particles": {"spacing": s}, "material": material, "fluid": [fluid], "boundary": bnd,
        "domain": {"min": [-L, -L, 0], "max": [L, L, lz], "periodic": [False, False, True]},
        "forces": {"gravity": [0, 0, 0]}, "time": {"mode": "fixed", "dt": dt, "end": 0.1},
        "viscosity": {"method": "implicit", **viscosity}})


def _theta(x, a):
    r = np.hypot(x[:, 0], x[:, 1])
    return r, (-x[:, 1] * a[:, 0] + x[:, 0] * a[:, 1]) / r


@pytest.mark.parametrize("geometry, bound", [("rings", 0.01), ("mesh", 0.03)])
def test_rotating_curved_wall_balances_the_exact_newtonian_profile(tmp_path, geometry, bound):
    """The viscous operator applied to the exact circular Couette profile of a Newtonian fluid,
    v_theta = A r + B / r, on the initial particles: the walls' share must balance the fluid's
    at both cylinders. Measured as the mean a_theta s^2 / nu of the fluid particles within one
    spacing of each wall, in units of OMEGA R1 (a velocity error of that order over one spacing).
    With the wall velocity taken at the wall particles (behind the face of the turning cylinder,
    slower by OMEGA times their depth) and mirrored, the first layer at the rotating wall was
    11 % short (and that run slipped 9 % there); with the surface velocity at the no-slip point
    on the face and the distance extrapolation, about 1 % (sampled tube meshes and the fluid
    cut from the cubic lattice: +1.1 / +0.02 %, mirrored -11.2 %; ring-packed fluid and
    cylinder walls: -0.35 / -0.77 %, mirrored -10.2 %; at 20 layers -0.09 / -0.18 %)."""
    nu = 0.2
    res = {}
    for mode in ("extrapolated", "mirrored"):
        sim = Simulation(circular_couette(tmp_path, 10, {"viscosity": nu}, geometry, wall_velocity=mode))
        p, s = sim.particles, sim.spacing
        r = np.hypot(p.x[:, 0], p.x[:, 1])
        vt = OMEGA * R1**2 / (R2**2 - R1**2) * (R2**2 / r - r)  # A r + B / r, 0 at R2
        p.v[:, 0] = -p.x[:, 1] / r * vt
        p.v[:, 1] = p.x[:, 0] / r * vt
        d = sim._stepper.discretise(p)
        visc = sim._stepper.viscosity
        scale = np.full(p.n, visc.scale)
        laplacian_local_scale(d.x, p.rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, d.h, d.period, visc.rho0,
                              visc.scale, scale)
        acc = np.zeros_like(p.x)
        laplacian_viscous_accel(d.x, p.v, p.rho, p.mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b, 1.0,
                                d.h, d.period, acc, scale, visc.wall_face)
        _, at = _theta(p.x, acc)
        unit = nu / s**2 * OMEGA * R1
        res[mode] = (at[r < R1 + s].mean() / unit, at[r > R2 - s].mean() / unit)
        print(f"{mode}: first-layer a_theta s^2 / nu / (omega R1): inner {100 * res[mode][0]:+.2f} %, "
              f"outer {100 * res[mode][1]:+.2f} %")
    assert abs(res["extrapolated"][0]) < bound and abs(res["extrapolated"][1]) < bound
    assert res["mirrored"][0] < -0.08  # the old wall velocity: the rotating wall pulls too weakly


def _torque_balance_reference(model, r):
    """v_theta(r) [m/s] of the steady circular Couette flow of a generalized-Newtonian fluid of
    kinematic viscosity model nu(gamma_dot): the torque per length is uniform, so
    rho nu(sqrt(2) |q|) |q| = C / r^2 with q = r d omega / dr (rheosph's shear rate of this
    flow is sqrt(2) |q|); omega(R1) = OMEGA, omega(R2) = 0 fix C."""
    from scipy.integrate import cumulative_trapezoid
    from scipy.optimize import brentq

    def q_of(tau):  # -q from nu(sqrt 2 q) q = tau (monotone for these fluids)
        return -brentq(lambda q: model.viscosity(np.array([math.sqrt(2.0) * q]))[0] * q - tau, 0.0, 1e7)

    def omega(c):
        return OMEGA + cumulative_trapezoid([q_of(c / a**2) / a for a in r], r, initial=0.0)

    c = brentq(lambda c: omega(c)[-1], 1e-8, 10.0)
    return r * omega(c)


def _circular_couette_error(tmp_path, fluid, operator, n=10):
    """Largest layer-mean v_theta error [fraction of OMEGA R1] of the run from rest to 0.15 s
    at dt = 1 ms, the layer means averaged over the steps after 0.1 s, against the 1-D torque
    balance of the full stress."""
    rheology = CASES[fluid][0]
    sim = Simulation(circular_couette(tmp_path, n, {"rheology": rheology}, dt=1e-3, operator=operator))
    s = sim.spacing
    edges = R1 + np.arange(n + 1) * s
    frames = []

    def sample(sim, st):
        if sim.time > 0.1:
            r, vt = _theta(sim.particles.x, sim.particles.v)
            frames.append([(r[(r >= a) & (r < b)].mean(), vt[(r >= a) & (r < b)].mean())
                           for a, b in zip(edges[:-1], edges[1:])])

    sim.run(until=0.15, callbacks=[sample])
    f = np.asarray(frames)  # (steps, layers, (r, v_theta))
    rc, vt = f[:, :, 0].mean(axis=0), f[:, :, 1].mean(axis=0)
    rr = np.linspace(R1, R2, 801)
    ref = np.interp(rc, rr, _torque_balance_reference(from_config(rheology), rr))
    err = (vt - ref) / (OMEGA * R1)
    print(f"{fluid}, {operator}: v_theta - reference, % of omega R1, by layer:", np.round(100 * err, 2))
    return float(np.abs(err).max())


@pytest.mark.slow
@pytest.mark.parametrize("fluid", ["power_law", "carreau_yasuda"])
def test_circular_couette_of_a_shear_thinning_fluid(tmp_path, fluid):
    """A shear-thinning fluid between the turning inner and the fixed outer cylinder, 10 layers
    (ring-packed gap, cylinder walls), from rest to 0.15 s (at least 4 times the gap's diffusion
    time at the lowest viscosity): within the issue's 2 % of OMEGA R1 of the 1-D torque balance.
    The power-law fluid (K = 0.5, n = 0.5) has mu proportional to r across the gap, so the
    (grad v)^T part of the stress matters (the Morris form's own continuum limit misses the
    torque balance by 6.3 %, benchmarks/circular_couette.py); the Table 3 fluid is near mu_inf
    at this rate (0.205-0.229 across the gap; the Morris limit misses by 0.37 %). Measured here:
    0.58 % and 1.71 %, 0.51 % and 1.72 % before the mass of ring-packed fluid was refitted to rho0
    (``Simulation``; the benchmark before it, dt = 0.5 ms to 0.2 s: 0.62 and 1.74 %, at 20 layers 0.46
    and 0.78 %); with the cubic lattice cut to the gap and sampled tube meshes the Table 3 fluid
    was 4.7 % off."""
    assert _circular_couette_error(tmp_path, fluid, "stress") < 0.02


@pytest.mark.slow
def test_circular_couette_morris_form_misses_the_full_stress(tmp_path):
    """The same power-law run with the Morris operator, div(mu grad v) only: it misses the
    torque balance of the full stress by about its continuum limit's 6.3 %, and so fails the
    2 % that the stress form meets. At 8 layers (10 for the stress form; the miss is the
    operator's, not the resolution's: 7.0 % at 10 layers) to keep the suite short."""
    assert _circular_couette_error(tmp_path, "power_law", "morris", n=8) > 0.04
