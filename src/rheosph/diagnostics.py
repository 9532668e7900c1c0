"""Step statistics and failure checks (NaN/Inf, particles leaving the domain)."""

from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from ._numba import SERIAL
from .linalg import dot


PHASES = ("neighbors", "density", "pressure", "viscosity", "rest")


@dataclass
class StepStats:
    """What one step did. Times are wall-clock seconds; t and dt are simulated seconds."""

    step: int
    t: float  #: simulated time at the end of the step [s]
    dt: float  #: step size [s]
    pressure_iterations: int
    density_error_avg: float  #: mean relative compression after the projection
    density_error_max: float  #: max relative compression after the projection
    pressure_converged: int = 1  #: 1 when the density solve reached pressure.eta, 0 when it stopped at max_iterations
    divergence_iterations: int = 0  #: velocity updates of the divergence solve (DFSPH)
    viscosity_iterations: int = 0
    viscosity_residual: float = 0.0
    kinetic_energy: float = 0.0  #: [J]
    confined: int = 0  #: particle coordinates the box-container fail-safe clamped this step
    wall_time: float = 0.0  #: [s]
    timings: dict = field(default_factory=dict)  #: phase -> wall seconds

    def to_row(self) -> dict:
        """Flat, ordered record for stats.csv."""
        row = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "timings"}
        for ph in PHASES:
            row[f"time_{ph}"] = self.timings.get(ph, 0.0)
        return row


def kinetic_energy(m: float, v: np.ndarray) -> float:
    """Total kinetic energy 1/2 m sum |v|^2 [J] of particles of mass m [kg] (``linalg.dot``:
    parallel, and the same on any thread count)."""
    v = np.ascontiguousarray(v, dtype=np.float64)
    return 0.5 * m * dot(v, v)


@njit(**SERIAL)
def _bad_counts(x, v, lo, hi, periodic):
    """(particles with a non-finite position or velocity, the first of them, particles outside
    [lo, hi] on a non-periodic axis, the first of them; -1: none). One serial pass, with no
    per-particle flag arrays to allocate and sum. As a parallel loop it compiled in 1.6-1.8 s
    against 0.4 s (a fresh install's start-up) and took 0.07 against 0.11 ms a step on the
    paper's column."""
    n = x.shape[0]
    n_bad = 0
    first_bad = n
    n_out = 0
    first_out = n
    for i in range(n):
        bad = False
        out = False
        for a in range(3):
            if not (np.isfinite(x[i, a]) and np.isfinite(v[i, a])):
                bad = True
            elif not periodic[a] and (x[i, a] < lo[a] or x[i, a] > hi[a]):
                out = True
        if bad:
            n_bad += 1
            first_bad = min(first_bad, i)
        elif out:
            n_out += 1
            first_out = min(first_out, i)
    return n_bad, first_bad if n_bad else -1, n_out, first_out if n_out else -1


def check_particles(x, v, lo, hi, periodic) -> str | None:
    """Describe the first problem found (non-finite values, particles outside [lo, hi]), or None."""
    nb, i, no, k = _bad_counts(x, v, np.asarray(lo, float), np.asarray(hi, float), np.asarray(periodic, dtype=np.bool_))
    if nb:
        return f"{nb} particle(s) with NaN/Inf position or velocity (first: particle {i})"
    if no:
        return (f"{no} particle(s) left the domain [{', '.join(f'{a:.4g}' for a in lo)}] - "
                f"[{', '.join(f'{a:.4g}' for a in hi)}] m (first: particle {k} at "
                f"{', '.join(f'{a:.4g}' for a in x[k])} m); the time step may be too large")
    return None
