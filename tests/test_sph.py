"""SPH operators against naive references and identities: density, alpha, momentum
conservation of pairwise pressure forces, strain rate of linear fields, and the strain
rate as the adjoint of the stress divergence."""

import numpy as np
import pytest

from naive import cubic_W_np, lattice, pairwise_density, viscous_accel
from rheosph.kernels import KERNELS, kernel_id
from rheosph.neighbors import Grid, bin_points, query
from rheosph.sph import Discretisation, density_alpha, divergence_all, pressure_accel_walls, strain_rate, wall_diagonal

Wf, dWf = KERNELS["cubic_spline"]  # Python-callable, for the references
W = dW = kernel_id("cubic_spline")  # what the operators take


def make(x, xb=None, h=0.1, m=1.0, psi=None, periodic=(False, False, False), lo=None, hi=None, gradients=False):
    """The discretisation of fluid ``x`` and walls ``xb``; ``gradients``: with the fluid pairs'
    kernel gradients stored (``within_support``, as the step stores them)."""
    from rheosph.sph import within_support

    xb = np.zeros((0, 3)) if xb is None else xb
    allx = np.concatenate([x, xb]) if len(xb) else x
    lo = allx.min(0) - h if lo is None else lo
    hi = allx.max(0) + h if hi is None else hi
    grid = Grid.build(lo, hi, h, periodic)
    ff = query(x, x, bin_points(x, grid), grid, h)
    fb = query(x, xb, bin_points(xb, grid), grid, h)
    bf = query(xb, x, bin_points(x, grid), grid, h)
    psi = np.ones(len(xb)) if psi is None else psi
    g = within_support(x, ff.start, ff.idx, m, h, W, dW, grid.period, exact=True,
                       gradient_pairs=ff.idx.size if gradients else 0)[5]
    assert g.shape == ((3, ff.idx.size) if gradients else (3, 0))
    return Discretisation.build(x, xb, ff, fb, bf, m, psi, psi / 1000.0, h, W, grid.period, ff_g=g)


def test_density_matches_pairwise_sum_with_boundary():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 0.5, (300, 3))
    xb = rng.uniform(0, 0.5, (100, 3)) - [0, 0, 0.3]
    psi = rng.uniform(0.5, 1.5, 100)
    d = make(x, xb, h=0.12, m=0.3, psi=psi)
    rho, alpha = np.zeros(300), np.zeros(300)
    density_alpha(d.x, d.xb, *d.fluid_lists, d.m, d.psi_b, d.h, W, dW, d.period, rho, alpha)
    np.testing.assert_allclose(rho, pairwise_density(x, 0.3, 0.12, cubic_W_np, xb, psi), rtol=1e-12)
    # alpha_i by an explicit loop (tests/naive-style)
    for i in range(0, 300, 37):
        g = np.zeros(3)
        gb = np.zeros(3)
        sq = 0.0
        for j in range(300):
            xij = x[i] - x[j]
            r = np.linalg.norm(xij)
            if 0 < r < 0.12:
                gw = 0.3 * dWf(r, 0.12) / r * xij
                g += gw
                sq += gw @ gw
        for b in range(100):
            xib = x[i] - xb[b]
            r = np.linalg.norm(xib)
            if 0 < r < 0.12:
                gb += psi[b] * dWf(r, 0.12) / r * xib
        assert alpha[i] == pytest.approx(rho[i] / ((g + gb) @ (g + gb) + sq), rel=1e-10)


@pytest.mark.parametrize("gradients", [False, True])
def test_pressure_forces_conserve_linear_and_angular_momentum(gradients):
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 0.6, (800, 3))
    d = make(x, h=0.1, m=0.7, gradients=gradients)
    rho = rng.uniform(900, 1100, 800)
    kappa = rng.uniform(0, 50, 800)
    a = np.zeros((800, 3))
    pressure_accel_walls(d.x, kappa / rho, np.zeros(0), d.xb, *d.fluid_gradient_lists, d.m, d.psi_b, d.period, a)
    F = d.m * a
    scale = np.abs(F).max()
    assert scale > 0
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-12 * scale * 800)  # g_ji = -g_ij exactly
    torque = np.cross(x, F).sum(axis=0)  # forces along x_ij: no torque
    # the stored gradients' three components are each rounded to float32 (6e-8 relative): a
    # pair force is along x_ij to that rounding (measured here: a torque of 9e-12 scale * 800)
    np.testing.assert_allclose(torque, 0.0, atol=(1e-9 if gradients else 1e-12) * scale * 800)


def test_strain_rate_of_linear_field_on_lattice_interior():
    """For v = A x, the SPH strain rate at an interior lattice particle is c (A + A^T), with c
    the lattice's first moment -V sum_k k_x^2 W'(|k|) / |k| (V = 1 / sum_k W, the summation
    volume): the same c at every spacing at fixed h / spacing, within 3 % of 1 for the cubic
    spline at h = 2 spacings. (A linear field does not get better as h shrinks: the operator
    is scale-free; its error is the lattice's moment, computed here independently.)"""
    A = np.array([[0.3, 1.0, -0.2], [0.1, -0.5, 0.4], [0.7, 0.0, 0.2]])
    exact = A + A.T
    for s in (0.1, 0.05):
        h = 2 * s
        k = np.arange(-2, 3) * s
        off = np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)
        r = np.linalg.norm(off, axis=1)
        near = r < h
        volume = 1.0 / sum(Wf(q, h) for q in r[near])
        c = -volume * sum(o[0] ** 2 * dWf(q, h) / q for o, q in zip(off[near], r[near]) if q > 0)
        assert abs(c - 1.0) < 0.03
        x = lattice(int(round(1.0 / s)), s)
        d = make(x, h=h, m=1000 * s**3)
        rho = np.full(len(x), 1000.0)
        # use the summation density so that m/rho_j is the particle volume
        alpha = np.zeros(len(x))
        density_alpha(d.x, d.xb, *d.fluid_lists, d.m, d.psi_b, d.h, W, dW, d.period, rho, alpha)
        g6 = np.zeros((len(x), 6))
        strain_rate(d.x, x @ A.T, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, 0.0, d.period, g6)
        inner = np.all((x > 0.3) & (x < 0.7), axis=1)
        G = g6[inner]
        got = np.stack([G[:, 0], G[:, 3], G[:, 4], G[:, 3], G[:, 1], G[:, 5], G[:, 4], G[:, 5], G[:, 2]], 1)
        np.testing.assert_allclose(got, np.broadcast_to(c * exact.ravel(), got.shape), rtol=1e-6, atol=1e-9)


def test_strain_rate_is_the_adjoint_of_the_stress_divergence():
    """x.(B y) == y.(B x) for B v = m v - dt m a(mu gamma(v)), per-particle mu, with walls:
    ``strain_rate`` is minus the adjoint, under the mass inner product, of the stress
    divergence of Eq. 10 (the reference ``naive.viscous_accel``)."""
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 0.5, (400, 3))
    xb = np.concatenate([rng.uniform(0, 0.5, (150, 3)) * [1, 1, 0] - [0, 0, 0.02]])
    d = make(x, xb, h=0.1, m=0.9, psi=np.full(150, 1.0))
    rho = rng.uniform(950, 1050, 400)
    mu = rng.uniform(0.1, 5.0, 400)

    def B(u):
        g = np.zeros((400, 6))
        strain_rate(d.x, u, rho, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, 1.0, d.period, g)
        a = np.zeros((400, 3))
        viscous_accel(d.x, rho, mu[:, None] * g, d.xb, *d.fluid_factor_lists, d.m, d.vol_b, 1.0, d.period, a)
        return d.m * (u - 1e-2 * a)

    for _ in range(3):
        u, w = rng.normal(size=(2, 400, 3))
        lhs, rhs = np.sum(u * B(w)), np.sum(w * B(u))
        assert lhs == pytest.approx(rhs, rel=1e-10)
        assert np.sum(u * B(u)) > 0


def test_divergence_of_uniform_translation_is_zero():
    x = lattice(8, 0.05)
    d = make(x, h=0.1, m=0.125)
    v = np.tile([0.3, -1.0, 2.0], (len(x), 1))
    out, outb = np.zeros(len(x)), np.zeros(0)
    divergence_all(d.x, v, d.xb, *d.pressure_lists, d.m, d.psi_b, d.period, out, outb)
    np.testing.assert_allclose(out, 0.0, atol=1e-9)


def _walled_cloud(seed, gradients=False):
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 0.5, (400, 3))
    g = (np.arange(12) + 0.5) / 24
    X, Y = np.meshgrid(g, g, indexing="ij")
    xb = np.stack([X.ravel(), Y.ravel(), np.full(X.size, -0.02)], 1)
    psi = rng.uniform(0.5, 1.5, len(xb))
    return rng, make(x, xb, h=0.1, m=0.9, psi=psi, gradients=gradients)


@pytest.mark.parametrize("gradients", [False, True])
def test_pressure_update_is_the_transpose_of_the_density_prediction(gradients):
    """<D v, pi> = <v, D^T pi> with a(pi) = -D^T pi, fluid and wall rows: the projection is
    symmetric (the walls do not feed energy into the fluid), from the pair factors and from
    the stored gradients."""
    rng, d = _walled_cloud(5, gradients)
    nf, nb = d.n, d.xb.shape[0]
    for _ in range(3):
        v = rng.normal(size=(nf, 3))
        pf, pb = rng.normal(size=nf), rng.normal(size=nb)
        df, db = np.zeros(nf), np.zeros(nb)
        divergence_all(d.x, v, d.xb, *d.pressure_lists, d.m, d.psi_b, d.period, df, db)
        a = np.zeros((nf, 3))
        pressure_accel_walls(d.x, pf, pb, d.xb, *d.fluid_gradient_lists, d.m, d.psi_b, d.period, a)
        lhs = df @ pf + db @ pb
        assert np.abs(db).max() > 0  # the walls take part
        assert lhs == pytest.approx(-np.sum(v * a), rel=1e-10)


def test_stored_gradients_are_the_factor_times_the_offset_and_give_the_same_sweeps():
    """The fluid pairs' gradients of ``within_support`` are dW/r x_ij (float32), and D v and
    D^T pi from them agree with the factor form to float32 rounding, walls included."""
    rng, d = _walled_cloud(8, gradients=True)
    _, ref = _walled_cloud(8)
    assert ref.ff_g.shape == (3, 0) and d.ff_g.shape == (3, d.ff_idx.size)
    rows = np.repeat(np.arange(d.n), np.diff(d.ff_start))
    offset = d.x[rows] - d.x[d.ff_idx]
    np.testing.assert_allclose(d.ff_g.T, ref.ff_f[:, None] * offset, rtol=1e-6, atol=0.0)
    nf, nb = d.n, d.xb.shape[0]
    v, pf, pb = rng.normal(size=(nf, 3)), rng.normal(size=nf), rng.normal(size=nb)
    out = []
    for disc in (d, ref):
        df, db, a = np.zeros(nf), np.zeros(nb), np.zeros((nf, 3))
        divergence_all(disc.x, v, disc.xb, *disc.pressure_lists, disc.m, disc.psi_b, disc.period, df, db)
        pressure_accel_walls(disc.x, pf, pb, disc.xb, *disc.fluid_gradient_lists, disc.m, disc.psi_b, disc.period, a)
        out.append((df, db, a))
    for got, want in zip(*out):
        assert np.abs(want).max() > 0
        np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-6 * np.abs(want).max())


def test_diagonal_of_the_pressure_system():
    """rho_i / alpha_i and wall_diagonal are the diagonal of D D^T (= |D^T e_a|^2)."""
    _, d = _walled_cloud(6)
    nf, nb = d.n, d.xb.shape[0]
    rho, alpha = np.zeros(nf), np.zeros(nf)
    density_alpha(d.x, d.xb, *d.fluid_lists, d.m, d.psi_b, d.h, W, dW, d.period, rho, alpha)
    diag_b = np.zeros(nb)
    wall_diagonal(d.x, d.xb, d.bf_start, d.bf_idx, d.m, d.h, dW, d.period, diag_b)
    a = np.zeros((nf, 3))
    for row in (0, 17, nf + 3, nf + 40):
        e = np.zeros(nf + nb)
        e[row] = 1.0
        pressure_accel_walls(d.x, e[:nf], e[nf:], d.xb, *d.fluid_gradient_lists, d.m, d.psi_b, d.period, a)
        expected = rho[row] / alpha[row] if row < nf else diag_b[row - nf]
        # the operators use float32 pair factors (sph.grad_factors), the diagonal float64
        assert np.sum(a * a) == pytest.approx(expected, rel=1e-6)


def test_density_from_the_verlet_filter_matches_density_alpha():
    """within_support (pairs of a list with a skin, kept within h) with density_alpha_walls
    gives the lists of a search at h, and the density and alpha of density_alpha."""
    from rheosph.sph import density_alpha_walls, within_support

    rng = np.random.default_rng(7)
    x = rng.uniform(0, 0.5, (400, 3))
    xb = rng.uniform(0, 0.5, (120, 3)) - [0, 0, 0.3]
    psi = rng.uniform(0.5, 1.5, 120)
    h = 0.1
    d = make(x, xb, h=h, m=0.4, psi=psi)
    grid = Grid.build(np.concatenate([x, xb]).min(0) - 0.2, np.concatenate([x, xb]).max(0) + 0.2, 1.3 * h)
    wide = query(x, x, bin_points(x, grid), grid, 1.3 * h)
    assert wide.idx.size > 1.5 * d.ff_idx.size
    start, idx, f, rho, gsum, _ = within_support(x, wide.start, wide.idx, 0.4, h, W, dW, grid.period)
    np.testing.assert_array_equal(start, d.ff_start)
    for i in range(0, 400, 23):
        assert sorted(idx[start[i]:start[i + 1]]) == sorted(d.ff_idx[d.ff_start[i]:d.ff_start[i + 1]])
    alpha = np.zeros(400)
    density_alpha_walls(x, xb, d.fb_start, d.fb_idx, psi, h, W, dW, grid.period, 0.4, gsum, rho, alpha)
    rho_ref, alpha_ref = np.zeros(400), np.zeros(400)
    density_alpha(d.x, d.xb, *d.fluid_lists, d.m, d.psi_b, d.h, W, dW, d.period, rho_ref, alpha_ref)
    np.testing.assert_allclose(rho, rho_ref, rtol=1e-12)
    np.testing.assert_allclose(alpha, alpha_ref, rtol=1e-10)

def test_within_support_of_exact_lists_skips_only_the_filter():
    """Lists from a search at h (exact=True: no filtering pass) give the same lists, factors,
    density and gradient sums as filtering those lists, and as filtering wider ones."""
    from rheosph.sph import within_support

    rng = np.random.default_rng(11)
    x = rng.uniform(0, 0.5, (500, 3))
    h = 0.1
    grid = Grid.build(x.min(0) - 0.2, x.max(0) + 0.2, 1.3 * h)
    exact = query(x, x, bin_points(x, grid), grid, h)
    wide = query(x, x, bin_points(x, grid), grid, 1.3 * h)
    fast = within_support(x, exact.start, exact.idx, 0.4, h, W, dW, grid.period, exact=True)
    slow = within_support(x, exact.start, exact.idx, 0.4, h, W, dW, grid.period)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    for a, b in zip(fast[2:], slow[2:]):  # the same sums, maybe reassociated (fast-math)
        np.testing.assert_allclose(a, b, rtol=1e-6 if a.dtype == np.float32 else 1e-12)
    filt = within_support(x, wide.start, wide.idx, 0.4, h, W, dW, grid.period)
    np.testing.assert_array_equal(fast[0], filt[0])
    np.testing.assert_allclose(fast[3], filt[3], rtol=1e-12)
    np.testing.assert_allclose(fast[4], filt[4], rtol=1e-10, atol=1e-12 * np.abs(filt[4]).max())


def test_within_support_stores_gradients_and_morris_weights_only_where_asked():
    """The three ways of storing the pairs (gradients and Morris weights, gradients only, none:
    one loop each in ``_support_sums``) give the same factors, density and alpha sums, and the
    stored rows are gradW_ij = f x_ij and f r^2 / (r^2 + MORRIS_EPS h^2), pair by pair, on
    Verlet lists and on a periodic axis."""
    from rheosph.sph import MORRIS_EPS, grad_factors, within_support

    rng = np.random.default_rng(13)
    x = rng.uniform(0, 0.5, (500, 3))
    h = 0.1
    for periodic in ((False, False, False), (True, False, False)):
        grid = Grid.build(np.zeros(3), np.full(3, 0.5), 1.3 * h, periodic)
        wide = query(x, x, bin_points(x, grid), grid, 1.3 * h, exclude_self=True)
        start, idx = _csr(wide)
        args = (x, start, idx, 0.4, h, W, dW, grid.period)
        both = within_support(*args, self_pair=False, gradient_pairs=idx.size, morris_weights=True)
        grads = within_support(*args, self_pair=False, gradient_pairs=idx.size)
        none = within_support(*args, self_pair=False, gradient_pairs=0)
        assert both[5].shape == (4, both[1].size) and grads[5].shape == (3, both[1].size)
        assert none[5].shape == (3, 0)
        for other in (grads, none):
            np.testing.assert_array_equal(other[0], both[0])
            np.testing.assert_array_equal(other[1], both[1])
            np.testing.assert_array_equal(other[2], both[2])
            np.testing.assert_allclose(other[3], both[3], rtol=1e-12)
            np.testing.assert_allclose(other[4], both[4], rtol=1e-10, atol=1e-12 * np.abs(both[4]).max())
        kept_start, kept_idx, f = both[0], both[1], both[2]
        np.testing.assert_array_equal(f, grad_factors(x, kept_start, kept_idx, x, h, dW, grid.period))
        rows = np.repeat(np.arange(x.shape[0]), np.diff(kept_start))
        dx = x[rows] - x[kept_idx]
        if periodic[0]:
            dx[:, 0] -= 0.5 * np.round(dx[:, 0] / 0.5)
        r2 = (dx * dx).sum(axis=1)
        assert r2.max() < h * h and (r2 > 0).all()
        f64 = f.astype(np.float64)
        for g in (both[5], grads[5]):
            ref = f64[:, None] * dx
            np.testing.assert_allclose(g[:3].T, ref, rtol=1e-6, atol=1e-6 * np.abs(ref).max())
        np.testing.assert_allclose(both[5][3], f64 * r2 / (r2 + MORRIS_EPS * h * h), rtol=1e-6)
        assert np.abs(both[5][3]).min() > 0.0


def test_within_support_without_the_self_pair_adds_its_density_term():
    """Lists searched without the self pair (as the step searches them) give the density and
    alpha sums of lists with it, exact or Verlet, and the same pair factors on the other pairs."""
    from rheosph.sph import within_support

    rng = np.random.default_rng(12)
    x = rng.uniform(0, 0.5, (500, 3))
    h = 0.1
    grid = Grid.build(x.min(0) - 0.2, x.max(0) + 0.2, 1.3 * h)
    cells = bin_points(x, grid)
    with_self = within_support(x, *_csr(query(x, x, cells, grid, h)), 0.4, h, W, dW, grid.period, exact=True)
    for radius, exact in ((h, True), (1.3 * h, False)):
        lists = query(x, x, cells, grid, radius, exclude_self=True)
        got = within_support(x, *_csr(lists), 0.4, h, W, dW, grid.period, exact=exact, self_pair=False)
        assert got[1].size == with_self[1].size - x.shape[0]
        np.testing.assert_allclose(got[3], with_self[3], rtol=1e-12)
        np.testing.assert_allclose(got[4], with_self[4], rtol=1e-10, atol=1e-12 * np.abs(with_self[4]).max())
        for i in range(0, 500, 37):
            a = dict(zip(got[1][got[0][i]:got[0][i + 1]], got[2][got[0][i]:got[0][i + 1]]))
            b = dict(zip(with_self[1][with_self[0][i]:with_self[0][i + 1]], with_self[2][with_self[0][i]:with_self[0][i + 1]]))
            assert b.pop(i) == 0.0 and a.keys() == b.keys()
            assert all(abs(a[j] - b[j]) <= 1e-6 * abs(b[j]) for j in a)


def _csr(lists):
    return lists.start, lists.idx


def _lattice_block(kernel, ratio, rho0):
    """A 14^3 cubic lattice of spacing s = 0.05 m, support h = ratio s, no walls:
    (s, h, x, d, m, inner) with its discretisation d, the mass m that puts an interior
    particle at exactly rho0 (computed here, not by the package) and the mask of the
    particles more than h inside the block (at least 9)."""
    s = 0.05
    h = ratio * s
    x = lattice(14, s)
    grid = Grid.build(x.min(0) - h, x.max(0) + h, h)
    none = np.zeros((0, 3))
    d = Discretisation.build(x, none, query(x, x, bin_points(x, grid), grid, h),
                             query(x, none, bin_points(none, grid), grid, h), query(none, x, bin_points(x, grid), grid, h),
                             1.0, np.zeros(0), np.zeros(0), h, kernel_id(kernel), grid.period)
    m = rho0 / sum(KERNELS[kernel][0](float(np.linalg.norm(k)) * s, h)
                   for k in np.ndindex(9, 9, 9) for k in [np.array(k) - 4] if np.linalg.norm(k) * s < h)
    inner = np.all((x > 0.1 + h) & (x < 0.7 - h), axis=1)
    assert inner.sum() > 8
    return s, h, x, d, m, inner


@pytest.mark.parametrize("kernel,ratio", [("cubic_spline", 2.0), ("cubic_spline", 3.0), ("wendland_c2", 2.0)])
def test_morris_laplacian_of_a_quadratic_is_exact_in_the_lattice_interior(kernel, ratio):
    """With ``morris_lattice_scale`` the pair Laplacian of v = (z^2 / 2 + x y, 0, 0) is nu (1, 0, 0)
    at interior lattice particles (it is exact for quadratics on the lattice by construction of
    the factor, for any spacing); the bare pair sum misses it by the factor, which is not
    1 (1.3 % at h = 2 spacing with the cubic spline)."""
    from rheosph.sph import laplacian_viscous_accel, morris_lattice_scale

    kid = kernel_id(kernel)
    rho0, nu = 1000.0, 0.3
    s, h, x, d, m, inner = _lattice_block(kernel, ratio, rho0)
    v = np.zeros_like(x)
    v[:, 0] = 0.5 * x[:, 2] ** 2 + x[:, 0] * x[:, 1]
    rho = np.full(len(x), rho0)
    mu = np.full(len(x), rho0 * nu)
    scale = morris_lattice_scale(s, h, kid)
    out = {}
    for c in (1.0, scale):
        a = np.zeros_like(x)
        laplacian_viscous_accel(d.x, v, rho, mu, d.xb, d.vb, d.wb, *d.fluid_factor_lists, m, d.psi_b, 1.0, d.h,
                                d.period, a, np.full(len(x), c), 0.0)
        out[c] = a[inner]
    np.testing.assert_allclose(out[scale][:, 0], nu, rtol=1e-6)  # the pair factors are float32
    np.testing.assert_allclose(out[scale][:, 1:], 0.0, atol=1e-6 * nu)
    assert out[1.0][:, 0].mean() / nu == pytest.approx(1.0 / scale, rel=1e-6)
    if (kernel, ratio) == ("cubic_spline", 2.0):
        assert abs(1.0 / scale - 1.0) > 0.01


@pytest.mark.parametrize("kernel,ratio", [("cubic_spline", 2.0), ("cubic_spline", 3.0), ("wendland_c2", 2.0)])
def test_lattice_gradient_scale_is_the_pressure_force_of_a_linear_pressure(kernel, ratio):
    """On interior lattice particles the pressure acceleration of a linear pressure
    p = c z is -(c / rho0) M along z, with M = ``lattice_gradient_scale``: 1.0201 at the
    defaults, so the multiplier that balances gravity is 2 % below rho0 g (H - z) and the
    projection reports it times M."""
    from rheosph.sph import lattice_gradient_scale

    rho0, c = 1000.0, -9810.0
    s, h, x, d, m, inner = _lattice_block(kernel, ratio, rho0)
    pi = c * x[:, 2] / rho0**2  # pi = p / rho^2 at rho = rho0
    a = np.zeros_like(x)
    pressure_accel_walls(d.x, pi, np.zeros(0), d.xb, *d.fluid_gradient_lists, m, d.psi_b, d.period, a, 1.0, False)
    scale = lattice_gradient_scale(s, h, *KERNELS[kernel])
    np.testing.assert_allclose(a[inner, 2], -c / rho0 * scale, rtol=1e-5)  # float32 pair factors
    np.testing.assert_allclose(a[inner, :2], 0.0, atol=1e-5 * abs(c) / rho0)
    if (kernel, ratio) == ("cubic_spline", 2.0):
        assert scale == pytest.approx(1.02007, abs=1e-5)
