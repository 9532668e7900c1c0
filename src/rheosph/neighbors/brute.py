"""O(N M) reference neighbour search, for tests only."""

import numpy as np


def brute_force(xq, xs, radius, period=(0.0, 0.0, 0.0), exclude_self=False):
    """List of sorted neighbour index arrays, one per query point (pairs with r < radius)."""
    xq = np.asarray(xq, dtype=np.float64)
    xs = np.asarray(xs, dtype=np.float64)
    period = np.asarray(period, dtype=np.float64)
    out = []
    for i in range(xq.shape[0]):
        d = xq[i] - xs
        for a in range(3):
            if period[a] > 0:
                d[:, a] -= period[a] * np.floor(d[:, a] / period[a] + 0.5)
        r2 = np.einsum("ij,ij->i", d, d)
        sel = np.nonzero(r2 < radius * radius)[0]
        if exclude_self:
            sel = sel[sel != i]
        out.append(np.sort(sel))
    return out
