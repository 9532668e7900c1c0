"""Slow, obviously correct reference implementations for the tests."""

import numpy as np


def cubic_W_np(r, h):
    q = np.asarray(r, float) / h
    k = 8.0 / (np.pi * h**3)
    return np.where(q <= 0.5, k * (6 * q**3 - 6 * q**2 + 1), np.where(q <= 1.0, 2 * k * (1 - q) ** 3, 0.0))


def pairwise_density(x, m, h, Wnp, xb=None, psi=None):
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    rho = (m * Wnp(d, h)).sum(axis=1)
    if xb is not None and len(xb):
        db = np.linalg.norm(x[:, None, :] - xb[None, :, :], axis=-1)
        rho += (psi[None, :] * Wnp(db, h)).sum(axis=1)
    return rho


def lattice(n, spacing, origin=(0.0, 0.0, 0.0)):
    """n[0] x n[1] x n[2] cubic lattice points at origin + (i + 0.5) spacing."""
    n = np.broadcast_to(np.asarray(n), (3,))
    axes = [origin[a] + (np.arange(n[a]) + 0.5) * spacing for a in range(3)]
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([c.ravel() for c in g], axis=1)
