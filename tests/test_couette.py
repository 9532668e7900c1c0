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

from rheosph import Simulation, load_scene
from rheosph.rheology import from_config
from rheosph.sph import laplacian_viscous_accel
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
    laplacian_viscous_accel(d.x, p.v, p.rho, p.mu, d.xb, d.vb, no_pairs, d.ff_idx[:0], d.ff_f[:0], d.fb_start,
                            d.fb_idx, d.fb_f, d.m, d.psi_b, 1.0, d.h, d.period, acc, sim._stepper.viscosity._scale)
    area = (8 * sim.spacing) ** 2
    top = p.x[:, 2] > H / 2
    return sim.mass * acc[top, 0].sum() / area, -sim.mass * acc[~top, 0].sum() / area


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
