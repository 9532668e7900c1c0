"""The viscous operator against the generalized-Newtonian stress (issue 13).

* On a periodic lattice, for a prescribed smooth viscosity mu(z) and a divergence-free
  v(x) with grad(mu) . (grad v)^T not zero, the discrete acceleration of the "stress"
  operator (the Morris pair Laplacian plus the (grad v)^T part) converges to
  (1/rho) div(mu (grad v + grad v^T)) as the spacing halves at fixed h / spacing; the
  Morris form alone misses the (grad v)^T term and does not converge.
* The implicit solve's first sweep of a step (``divergence_and_shear_rate``) gives the same
  shear rate, gradient, D v (fluid and wall rows) and Laplacian normalisation as the kernels
  that compute each alone, on a dam break with walls and a free surface; the deferred stress
  from packed rows (``transpose_stress_packed``) the same as from the positions.
* On a small block with walls, the implicit matrix A = I - dt L_mu is symmetric to round-off
  and positive definite, and one implicit step damps a velocity that alternates between
  particle layers.
"""

import dataclasses
import math

import numpy as np

from rheosph import Simulation, load_scene
from rheosph.sph import laplacian_viscous_accel
from rheosph.sph import divergence_all
from rheosph.sph.viscous import (PACKED_COLUMNS, corrected_shear_rate, divergence_and_shear_rate, laplacian_apply,
                                 laplacian_assemble, laplacian_local_scale, laplacian_local_scale_transpose,
                                 transpose_stress_accel, transpose_stress_packed)

MU0 = 1000.0  # [Pa s]


def _periodic_lattice(n):
    L = 1.0
    sim = Simulation(load_scene({
        "particles": {"spacing": L / n},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [L, L, L]}],
        "forces": {"gravity": [0, 0, 0]},
        "domain": {"min": [0, 0, 0], "max": [L, L, L], "periodic": [True, True, True]},
    }))
    return sim, sim._stepper.discretise(sim.particles)


def _errors(n):
    """(Morris, stress) largest error of the acceleration over the largest exact value."""
    sim, d = _periodic_lattice(n)
    x, rho = sim.particles.x, sim.particles.rho
    k = 2.0 * math.pi
    v = np.stack([np.sin(k * x[:, 1]), np.zeros(d.n), np.sin(k * x[:, 0])], axis=1)  # div v = 0
    mu = MU0 * (1.0 + 0.5 * np.sin(k * x[:, 2]))
    # div(mu (grad v + grad v^T)): the x row has grad mu . (grad v)^T = mu'(z) dv_z/dx
    exact = np.stack([-k * k * mu * np.sin(k * x[:, 1]) + 0.5 * MU0 * k * k * np.cos(k * x[:, 2]) * np.cos(k * x[:, 0]),
                      np.zeros(d.n), -k * k * mu * np.sin(k * x[:, 0])], axis=1) / rho[:, None]
    scale = np.full(d.n, sim._stepper.viscosity.scale)
    lap = np.zeros_like(x)
    laplacian_viscous_accel(d.x, v, rho, mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b, 1.0, d.h, d.period,
                            lap, scale, 0.0)
    grad = np.zeros((d.n, 9))
    corrected_shear_rate(d.x, v, rho, d.xb, np.zeros((0, 3)), np.zeros((0, 3)), *d.fluid_factor_lists, d.m, d.psi_b,
                         d.vol_b, 1.0, d.period, True, np.zeros(d.n), grad, 0.0)
    tr = np.zeros_like(x)
    transpose_stress_accel(d.x, rho, mu, grad, d.ff_start, d.ff_idx, d.ff_f, d.m, d.period, tr)
    # the implicit solve takes the same term, and the Laplacian's local normalisation, from one sweep
    # (rest densities that make every row an interior one, then every row a free-surface one),
    # from the pair offsets, or from the stored float32 gradients (the same to their rounding)
    by_factors = dataclasses.replace(d, ff_g=None)
    assert d.ff_g.shape[1] == d.ff_idx.shape[0]
    for rho0, interior in ((rho.min(), True), (2.0 * rho.max(), False)):
        for lists, tol in ((by_factors, 1e-12), (d, 1e-6)):
            fused, s_fused, s_alone = np.zeros_like(x), np.zeros(d.n), np.zeros(d.n)
            rest = (d.m, d.vol_b, d.h, d.period, rho0, 0.5)
            laplacian_local_scale_transpose(d.x, rho, mu, grad, d.xb, *lists.fluid_gradient_lists, *rest, s_fused,
                                            fused)
            laplacian_local_scale(d.x, rho, d.xb, *d.fluid_factor_lists, *rest, s_alone)
            np.testing.assert_allclose(fused, tr, rtol=0.0, atol=tol * np.abs(tr).max())
            np.testing.assert_allclose(s_fused, s_alone, rtol=1e-14 if tol < 1e-6 else tol)
            assert np.all(s_alone != 0.5) if interior else np.all(s_alone == 0.5)
            # the step's first sweep computes the same normalisation (the same sums, in another
            # vectorised order), and the deferred stress then comes from the packed rows alone
            s_first, no = np.zeros(d.n), np.zeros(0)
            divergence_and_shear_rate(d.x, np.zeros_like(x), rho, d.xb, d.vb, d.wb, *lists.fluid_gradient_lists, d.m,
                                      d.psi_b, d.vol_b, 1.0, d.period, True, np.zeros(d.n), np.zeros((0, 9)), 0.0, no,
                                      d.bf_start, d.bf_idx, d.bf_f, no, s_first, d.h, rho0, 0.5)
            np.testing.assert_allclose(s_first, s_fused, rtol=1e-14)
        packed = np.full_like(x, np.nan)
        transpose_stress_packed(rho, mu, grad, d.ff_start, d.ff_idx, d.ff_g, d.m, np.zeros((d.n, PACKED_COLUMNS)),
                                packed)
        np.testing.assert_allclose(packed, tr, rtol=0.0, atol=1e-6 * np.abs(tr).max())
    ref = np.abs(exact).max()
    return np.abs(lap - exact).max() / ref, np.abs(lap + tr - exact).max() / ref


def test_stress_operator_converges_to_the_generalized_newtonian_stress_and_morris_does_not():
    errs = {n: _errors(n) for n in (8, 16, 32)}
    for n, (morris, stress) in errs.items():
        print(f"spacing 1/{n}: Morris {100 * morris:.2f} %, stress {100 * stress:.3f} %")
    morris = [errs[n][0] for n in (8, 16, 32)]
    stress = [errs[n][1] for n in (8, 16, 32)]
    assert stress[1] < stress[0] / 3 and stress[2] < stress[1] / 3  # at least second order
    assert stress[2] < 0.01
    assert min(morris) > 0.2  # the missing (grad v)^T term: about 30 % at every spacing


def _block():
    s = 0.1
    sim = Simulation(load_scene({
        "particles": {"spacing": s},
        "material": {"rheology": {"model": "power_law", "K": 0.5, "n": 0.5, "mu_min": 1e-3, "mu_max": 50.0}},
        "fluid": [{"shape": "box", "min": [0, 0, 0], "max": [0.4, 0.4, 0.4]}],
        "boundary": [{"type": "box", "min": [0, 0, 0], "max": [0.4, 0.4, 0.4], "open_top": False}],
        "forces": {"gravity": [0, 0, 0]},
    }))
    d = sim._stepper.discretise(sim.particles)
    rng = np.random.default_rng(3)
    mu = 1000.0 * rng.uniform(0.5, 2.0, d.n)  # a viscosity varying from particle to particle [Pa s]
    return sim, d, mu


def _matrix(sim, d, mu, dt):
    """A = I - dt L_mu as a dense (3N, 3N) matrix, column by column."""
    visc = sim._stepper.viscosity
    rho = sim.particles.rho
    scale = np.full(d.n, visc.scale)
    n3 = 3 * d.n
    A = np.zeros((n3, n3))
    e = np.zeros((d.n, 3))
    acc = np.zeros((d.n, 3))
    for c in range(n3):
        e[:] = 0.0
        e.flat[c] = 1.0
        laplacian_viscous_accel(d.x, e, rho, mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b, 1.0, d.h,
                                d.period, acc, scale, sim._stepper.viscosity.wall_face)
        A[:, c] = (e - dt * acc).ravel()
    return A


def test_first_sweep_of_a_step_matches_the_kernels_it_replaces():
    sim = Simulation(load_scene("default", overrides=["particles.spacing=0.04", "material.viscosity=1.0",
                                                      "viscosity.method=implicit"]))
    for _ in range(40):  # the column slumps: walls, a free surface, a sheared flow
        sim.step()
    d = sim._stepper.discretise(sim.particles)
    x, v, rho = d.x, sim.particles.v, sim.particles.rho
    n, nb = d.n, d.xb.shape[0]
    assert nb > 0 and np.abs(v).max() > 0.1
    face = sim._stepper.viscosity.wall_face
    gam, grad = np.zeros(n), np.zeros((n, 9))
    corrected_shear_rate(x, v, rho, d.xb, d.vb, d.wb, *d.fluid_factor_lists, d.m, d.psi_b, d.vol_b, 1.0, d.period, True,
                         gam, grad, face)
    div, div_b = np.zeros(n), np.zeros(nb)
    # the Laplacian's local normalisation (free-surface rows keep the fallback)
    rho0, fallback, scale = sim.rho0, 0.5, np.zeros(n)
    laplacian_local_scale(x, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, d.h, d.period, rho0, fallback, scale)
    assert np.any(scale == fallback) and np.any(scale != fallback)
    # from the pair factors and positions (the stored float32 gradients give the same to their
    # rounding, tests/test_sph.py)
    by_factors = dataclasses.replace(d, ff_g=None)
    assert d.ff_g.shape[1] == d.ff_idx.shape[0] and by_factors.ff_g.shape[1] == 0
    divergence_all(x, v, d.xb, *by_factors.pressure_lists, d.m, d.psi_b, d.period, div, div_b)
    assert np.abs(div_b).max() > 0.0  # walls take part
    # from the pair offsets (the step's first sweep where it stores no gradients): the same
    # sums; from the stored float32 gradients (the step's way): the same to their rounding
    for lists, tol in ((by_factors, 1e-13), (d, 1e-6)):
        out = [np.zeros(n), np.zeros((n, 9)), np.zeros(n), np.zeros(nb), np.zeros(n)]
        divergence_and_shear_rate(x, v, rho, d.xb, d.vb, d.wb, *lists.fluid_gradient_lists, d.m, d.psi_b, d.vol_b, 1.0,
                                  d.period, True, out[0], out[1], face, out[2], d.bf_start, d.bf_idx, d.bf_f, out[3],
                                  out[4], d.h, rho0, fallback)
        for got, ref in zip(out, (gam, grad, div, div_b, scale)):
            np.testing.assert_allclose(got, ref, rtol=0.0, atol=tol * np.abs(ref).max())
    # the deferred stress of the solve's sweep after the first one (the step's way, from packed
    # rows and the stored gradients) against the kernel from the positions, with a viscosity
    # that varies from particle to particle
    mu = 1.0 + np.random.default_rng(5).uniform(0.0, 2.0, n)
    tr, packed = np.zeros((n, 3)), np.full((n, 3), np.nan)
    transpose_stress_accel(x, rho, mu, grad, d.ff_start, d.ff_idx, d.ff_f, d.m, d.period, tr)
    transpose_stress_packed(rho, mu, grad, d.ff_start, d.ff_idx, d.ff_g, d.m, np.zeros((n, PACKED_COLUMNS)), packed)
    assert np.abs(tr).max() > 0.0
    np.testing.assert_allclose(packed, tr, rtol=0.0, atol=1e-6 * np.abs(tr).max())


def test_implicit_matrix_is_symmetric_positive_definite_and_its_diagonal_exact():
    sim, d, mu = _block()
    dt = 1e-2
    A = _matrix(sim, d, mu, dt)
    assert np.abs(A - A.T).max() <= 1e-12 * np.abs(A).max()
    lam = np.linalg.eigvalsh(0.5 * (A + A.T))
    assert lam.min() > 0.0
    print(f"{d.n} particles: eigenvalues of A in [{lam.min():.4f}, {lam.max():.1f}]")
    stored = {}
    # the stored matrix (float32 pair weights) from the pair offsets, and the step's way: from
    # the pairs' geometric weights stored with their gradients (the fourth row of ff_g,
    # within_support), no positions in the assembly
    assert sim._stepper.viscosity.pair_weights and d.ff_g.shape == (4, d.ff_idx.shape[0])
    for name, pair_w in (("offsets", np.zeros(0, dtype=np.float32)), ("weights", d.ff_g[3])):
        weight, coef, diag = np.zeros(d.ff_idx.shape[0], dtype=np.float32), np.zeros((d.n, 5)), np.zeros((d.n, 3))
        laplacian_assemble(d.x, sim.particles.rho, mu, d.xb, *d.fluid_factor_lists, d.m, d.psi_b, 1.0, d.h,
                           d.period, dt, np.full(d.n, sim._stepper.viscosity.scale), sim._stepper.viscosity.wall_face,
                           weight, coef, diag, pair_w)
        # applied column by column: A to float32 rounding, and exactly symmetric (w_ij and w_ji
        # are the same float)
        S = np.zeros_like(A)
        e, out = np.zeros((d.n, 3)), np.zeros((d.n, 3))
        for c in range(A.shape[0]):
            e[:] = 0.0
            e.flat[c] = 1.0
            laplacian_apply(e, d.ff_start, d.ff_idx, weight, coef, dt, out)
            S[:, c] = out.ravel()
        assert np.abs(S - A).max() <= 1e-6 * np.abs(A).max()
        assert np.abs(S - S.T).max() <= 1e-12 * np.abs(S).max()
        stored[name] = weight, coef, diag
    np.testing.assert_allclose(stored["offsets"][2].ravel(), np.diag(A), rtol=1e-12)  # the exact diagonal
    np.testing.assert_allclose(stored["weights"][0], stored["offsets"][0], rtol=1e-6)
    np.testing.assert_array_equal(stored["weights"][1], stored["offsets"][1])  # the wall part: the same code
    np.testing.assert_allclose(stored["weights"][2], stored["offsets"][2], rtol=1e-6)  # the weights are float32


def test_implicit_step_damps_a_layer_alternating_velocity():
    """v_x = +-1 from one particle layer to the next (the mode two first derivatives cannot
    see): one implicit solve at nu dt / h^2 of about 1 takes out more than 90 % of it."""
    sim, d, mu = _block()
    z = sim.particles.x[:, 2]
    layer = np.floor(z / sim.spacing).astype(int)
    v = np.zeros((d.n, 3))
    v[:, 0] = np.where(layer % 2 == 0, 1.0, -1.0)
    dt = (sim.h ** 2) / (mu.mean() / 1000.0)
    A = _matrix(sim, d, mu, dt)
    u = np.linalg.solve(A, v.ravel())
    assert np.linalg.norm(u) < 0.1 * np.linalg.norm(v.ravel())
