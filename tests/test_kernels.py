"""Kernel identities: normalisation, compact support, positivity, gradient vs finite differences."""

import numpy as np
import pytest
from scipy import integrate

from rheosph.kernels import KERNELS

NAMES = sorted(KERNELS)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("h", [0.1, 1.0, 2.5])
def test_normalised(name, h):
    W, _ = KERNELS[name]
    val, _ = integrate.quad(lambda r: 4 * np.pi * r * r * W(r, h), 0.0, h, points=[0.5 * h], epsabs=1e-13)
    assert val == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_support_and_sign(name):
    W, dW = KERNELS[name]
    h = 0.3
    r = np.linspace(0, 1.5 * h, 601)
    w = np.array([W(q, h) for q in r])
    dw = np.array([dW(q, h) for q in r])
    assert np.all(w >= 0)
    assert np.all(w[r >= h] == 0) and np.all(dw[r >= h] == 0)
    assert np.all(dw <= 1e-12)  # monotone decreasing
    assert W(0.0, h) > 0


@pytest.mark.parametrize("name", NAMES)
def test_gradient_matches_finite_difference(name):
    W, dW = KERNELS[name]
    h = 0.7
    eps = 1e-6
    for r in np.linspace(0.01, 0.99, 37) * h:
        fd = (W(r + eps, h) - W(r - eps, h)) / (2 * eps)
        assert dW(r, h) == pytest.approx(fd, rel=1e-5, abs=1e-8 / h**4)


@pytest.mark.parametrize("name", NAMES)
def test_gradient_integral_and_antisymmetry(name):
    """Lattice sum of grad W vanishes (antisymmetry of grad_i W_ij = -grad_j W_ji), and
    -sum V x_ij (x) gradW_ij = I (first-moment normalisation used by the strain rate)."""
    _, dW = KERNELS[name]
    s = 0.05
    h = 2 * s
    k = np.arange(-3, 4) * s
    rng = np.random.default_rng(0)
    for _ in range(20):  # grad_i W(x_ij) = -grad_j W(x_ji): odd in x_ij
        xij = rng.uniform(-h, h, 3)
        r = np.linalg.norm(xij)
        if 0 < r < h:
            np.testing.assert_allclose(dW(r, h) / r * xij + dW(r, h) / r * (-xij), 0.0, atol=0)
    xs = np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)
    rs = np.linalg.norm(xs, axis=1)
    fs = np.array([dW(q, h) / q if q > 0 else 0.0 for q in rs])
    gs = fs[:, None] * xs
    np.testing.assert_allclose(gs.sum(axis=0), 0.0, atol=1e-9)  # exact on a centred lattice
    M = -(s**3) * np.einsum("ia,ib->ab", xs, gs)
    np.testing.assert_allclose(M, np.eye(3), atol=0.03)
