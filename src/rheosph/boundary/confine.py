"""A fail-safe that keeps fluid particles inside box containers.

The pressure keeps fluid off the walls wherever the fluid is dense enough to be
compressed against them. A lone splash particle is not: its density stays below rho0
even touching the wall, so the density constraint never acts on it, and at speed it can
pass between wall particles. For box containers this module clamps such a particle back
to the inner side of the wall particles' first layer and removes its outward velocity
(an inelastic, frictionless wall). It acts only on particles inside the container's
wall shell, below the top of an open container.
"""

import numpy as np
from numba import njit

from .._numba import SERIAL


@njit(**SERIAL)
def _confine(x, v, lo, hi, shell, faces, periodic, margin, counts):
    # serial: a few compares per particle
    n = x.shape[0]
    for i in range(n):
        hits = 0
        for k in range(lo.shape[0]):
            inside_shell = True
            for a in range(3):
                if periodic[a]:
                    continue
                if x[i, a] < lo[k, a] - shell[k] or x[i, a] > hi[k, a] + shell[k]:
                    inside_shell = False
                # beyond a face that has no wall (an open top): not in this container
                if (not faces[k, 2 * a] and x[i, a] < lo[k, a]) or (not faces[k, 2 * a + 1] and x[i, a] > hi[k, a]):
                    inside_shell = False
            if not inside_shell:
                continue
            for a in range(3):
                if periodic[a]:
                    continue
                low = lo[k, a] + margin
                if faces[k, 2 * a] and x[i, a] < low:
                    x[i, a] = low
                    if v[i, a] < 0.0:
                        v[i, a] = 0.0
                    hits += 1
                high = hi[k, a] - margin
                if faces[k, 2 * a + 1] and x[i, a] > high:
                    x[i, a] = high
                    if v[i, a] > 0.0:
                        v[i, a] = 0.0
                    hits += 1
        counts[i] = hits


class BoxConfinement:
    """Clamp fluid particles into box containers.

    Parameters
    ----------
    boxes : list of (inner_min, inner_max, shell_thickness, faces)
        Inner faces [m], wall thickness [m] (layers * spacing), and the six flags
        (-x, +x, -y, +y, -z, +z) of the faces that have a wall (``BoundaryBox.face_flags``).
    periodic : (3,) bool
        Periodic axes: no clamping along them.
    margin : float
        Closest allowed distance to an inner face [m] (a quarter of the spacing: the
        wall's first particle layer sits half a spacing outside the face).
    """

    def __init__(self, boxes, margin, periodic=(False, False, False)):
        self.lo = np.array([b[0] for b in boxes], dtype=np.float64).reshape(-1, 3)
        self.hi = np.array([b[1] for b in boxes], dtype=np.float64).reshape(-1, 3)
        self.shell = np.array([b[2] for b in boxes], dtype=np.float64)
        self.faces = np.array([tuple(b[3]) for b in boxes], dtype=np.bool_).reshape(-1, 6)
        self.margin = float(margin)
        self.periodic = np.array(periodic, dtype=np.bool_)
        self._counts = np.zeros(0, dtype=np.int64)

    def __call__(self, x, v) -> int:
        """Clamp in place; return the number of clamped coordinates."""
        if self.lo.shape[0] == 0:
            return 0
        if self._counts.shape[0] != x.shape[0]:
            self._counts = np.zeros(x.shape[0], dtype=np.int64)
        _confine(x, v, self.lo, self.hi, self.shell, self.faces, self.periodic, self.margin, self._counts)
        return int(self._counts.sum())
