"""A prototype pressure solver for water at rest (issue 12), measured against the default one.

    python benchmarks/incremental_projection.py                   # 20 layers, periodic sides, 3 s
    python benchmarks/incremental_projection.py --layers 30 --time 6.4
    python benchmarks/incremental_projection.py --walls           # the closed tank: fails

Not the package's solver: a script that drives the package's neighbour search, density and
divergence kernels with a different pressure step, to measure whether the idea is worth
building. Each step (fixed dt, no divergence solve):

1. v* = v + dt g + dt a_n, with a_n = -(1/rho_i) M_i^-1 sum_j V_j (p_j - p_i) gradW_ij the
   renormalised (first-order consistent) gradient of the last step's pressure p_n, fluid and
   wall particles (walls with their solved pressure). Unlike the symmetric sum form, it is
   exact for a linear pressure on any particle arrangement, so the hydrostatic part of the
   pressure balances gravity whatever the disorder;
2. the increment phi of pi = p / rho^2 from a relaxed Jacobi iteration (omega 0.5) of the
   usual projection, with increments of both signs and the total pi_n + phi kept >= 0,
   until the mean |rho* - rho0| / rho0 over the particles that carry pressure or are
   compressed is <= eta (1e-5 here); the velocity correction is the usual -dt D^T phi;
3. p = p_n + rho^2 phi, then p <- p + 0.1 s^2 L(p), with L the pair (Morris) Laplacian: the
   consistent gradient does not see a pressure that alternates between lattice layers, and
   without this filter such a pattern grew until the column blew up (measured);
4. the package's viscous step, then x += dt v.

Printed: max |v| / sqrt(gH), rms |v|, the centre of mass against its start, the L2 error
of the interior pressure (more than two spacings from floor and surface) relative to
rho g H, and the iterations, every 1/20 of the run; then the same tank with the package's
defaults (``Simulation.step``) unless ``--no-default``. One thread: NUMBA_NUM_THREADS=1.
"""

import argparse
import math
import sys
import time

import numpy as np
from numba import njit

from rheosph import Simulation
from rheosph.sph.wall_pressure import divergence_all, pressure_accel_walls
from tank_at_rest import PERIODIC_SIDES, RHO0, G, H, scene  # benchmarks/ is on the path when run as a script

OMEGA, FILTER = 0.5, 0.1


def tank(layers, walls, dt):
    """The water tank of tank_at_rest.py at the fixed step ``dt`` [s], periodic across x and y
    unless ``walls``."""
    return Simulation(scene(layers, ['time.mode="fixed"', f"time.dt={dt!r}"] + ([] if walls else [PERIODIC_SIDES])))


@njit(cache=False)
def _offset(xi, y, j, period):
    d = xi - y[j]
    for a in range(3):
        if period[a] > 0.0:
            d[a] -= period[a] * math.floor(d[a] / period[a] + 0.5)
    return d


@njit(cache=False)
def consistent_pressure_accel(x, p, rho, xb, p_b, rho_b, psi_b, vol_b, ff_start, ff_idx, ff_f, fb_start, fb_idx,
                              fb_f, m, period, det_min, out, det):
    """a_i = -(1/rho_i) M_i^-1 sum_j V_j (p_j - p_i) gradW_ij (fluid and wall neighbours),
    M_i = sum_j V_j (x_j - x_i) (x) gradW_ij, where det M_i >= ``det_min`` (a full
    neighbourhood has det 1); elsewhere (the free surface) the symmetric sum form -D^T pi.
    ``det`` receives det M_i."""
    for i in range(x.shape[0]):
        g = np.zeros(3)
        a_sum = np.zeros(3)
        M = np.zeros((3, 3))
        ki = p[i] / rho[i] ** 2
        for s in range(ff_start[i], ff_start[i + 1]):
            j = ff_idx[s]
            d = _offset(x[i], x, j, period)
            f = m / rho[j] * ff_f[s]
            g += (p[j] - p[i]) * f * d
            M -= f * np.outer(d, d)
            a_sum -= m * (ki + p[j] / rho[j] ** 2) * ff_f[s] * d
        for s in range(fb_start[i], fb_start[i + 1]):
            b = fb_idx[s]
            d = _offset(x[i], xb, b, period)
            f = vol_b[b] * fb_f[s]
            g += (p_b[b] - p[i]) * f * d
            M -= f * np.outer(d, d)
            a_sum -= (psi_b[b] * ki + m * p_b[b] / rho_b[b] ** 2) * fb_f[s] * d
        det[i] = np.linalg.det(M)
        if det[i] >= det_min:
            out[i] = -np.linalg.solve(M, g) / rho[i]
        else:
            out[i] = a_sum


@njit(cache=False)
def pair_laplacian(x, p, rho, xb, p_b, vol_b, ff_start, ff_idx, ff_f, fb_start, fb_idx, fb_f, m, period, keep, out):
    """L(p)_i = sum_j 2 V_j (p_i - p_j) F_ij (F = dW/dr / r < 0), fluid and wall neighbours,
    where ``keep[i]``; 0 elsewhere."""
    for i in range(x.shape[0]):
        if not keep[i]:
            out[i] = 0.0
            continue
        acc = 0.0
        for s in range(ff_start[i], ff_start[i + 1]):
            j = ff_idx[s]
            acc += 2.0 * m / rho[j] * (p[i] - p[j]) * ff_f[s]
        for s in range(fb_start[i], fb_start[i + 1]):
            acc += 2.0 * vol_b[fb_idx[s]] * (p[i] - p_b[fb_idx[s]]) * fb_f[s]
        out[i] = acc


def prototype_step(sim, dt, index, eta, max_iterations, det_min):
    """One step of the prototype (module docstring); returns its iteration count."""
    st, pr, state, bnd = sim._stepper, sim._stepper.pressure, sim.particles, sim.boundary
    st.resort(state, index)
    d = st.discretise(state)
    pr.prepare(d, state.rho, st.rho0)
    nf, ntot = d.n, pr._m
    act = d.boundary_index()
    rho_all, inv_diag = pr._rho[:ntot].copy(), pr._inv_diag[:ntot].copy()
    p_n = np.concatenate([state.p, bnd.p[act]])
    p_n[inv_diag == 0.0] = 0.0
    pi_n = p_n / rho_all ** 2
    lists = (d.ff_start.astype(np.int64), d.ff_idx.astype(np.int64), d.ff_f, d.fb_start.astype(np.int64),
             d.fb_idx.astype(np.int64), d.fb_f)
    period = np.asarray(d.period, dtype=np.float64)
    a_n, det = np.zeros_like(state.v), np.zeros(nf)
    consistent_pressure_accel(d.x, p_n[:nf], state.rho, d.xb, p_n[nf:], rho_all[nf:], d.psi_b, d.vol_b, *lists, d.m,
                              period, det_min, a_n, det)
    state.v += dt * (st.accel + a_n)
    phi, drho = np.zeros(ntot), np.zeros(ntot)
    it = 0
    while True:
        divergence_all(d.x, state.v, d.xb, *d.pressure_lists, d.m, d.psi_b, d.period, drho[:nf], drho[nf:])
        e = rho_all + dt * drho - st.rho0
        on = ((pi_n + phi > 0.0) | (e > 0.0)) & (inv_diag > 0.0)
        err = float(np.mean(np.abs(e[:nf]) * on[:nf])) / st.rho0
        if (err <= eta and it >= 2) or it >= max_iterations:
            break
        new = np.maximum(phi + np.where(inv_diag > 0.0, OMEGA * e * inv_diag / dt ** 2, 0.0), -pi_n)
        dphi, phi = new - phi, new
        pressure_accel_walls(d.x, dphi[:nf], dphi[nf:], d.xb, *d.fluid_gradient_lists, d.m, d.psi_b, d.period,
                             state.v, dt, True)
        it += 1
    p = (pi_n + phi) * rho_all ** 2
    bnd.p[:] = 0.0
    bnd.p[act] = p[nf:]
    lap = np.zeros(nf)
    pair_laplacian(d.x, p[:nf], state.rho, d.xb, p[nf:], d.vol_b, *lists, d.m, period, det >= det_min, lap)
    state.p[:] = p[:nf] + FILTER * sim.spacing ** 2 * lap
    st.viscosity.apply(d, state.v, state.rho, state.mu, state.gamma_dot, dt, True, state.grad_v, state.a_visc)
    st.advect(state, dt, index, sim.time)
    sim.time += dt
    sim.step_count += 1
    return it


def run(sim, t_end, step, label):
    """Run to ``t_end`` with ``step(k) -> iterations``; print the table; return the summary."""
    x0 = sim.particles.x[:, 2].mean()
    s, t_late, nxt, late, its = sim.spacing, 5 * math.sqrt(H / G), 0.0, 0.0, []
    print(f"\n{label}: {sim.particles.n} fluid particles")
    print(f"{'t [s]':>6} {'max|v|/sqrt(gH)':>15} {'rms |v| m/s':>11} {'centre mm':>9} {'p L2':>7} {'its':>5}")
    t0 = time.perf_counter()
    k = 0
    while sim.time < t_end - 1e-12:
        try:
            its.append(step(k))
        except Exception as exc:  # a blown-up run is a result here
            print(f"  failed at t = {sim.time:.3f} s: {str(exc)[:120]}")
            return None
        k += 1
        v, x = sim.particles.v, sim.particles.x
        sp = np.linalg.norm(v, axis=1)
        if sim.time >= t_late:
            late = max(late, float(sp.max()))
        if sim.time >= nxt - 1e-12:
            nxt += t_end / 20
            top = x[:, 2].max()
            inner = (x[:, 2] > 2 * s) & (x[:, 2] < top - 2 * s)
            l2 = np.sqrt(np.mean((sim.particles.p[inner] - RHO0 * G * (H - x[inner, 2])) ** 2)) / (RHO0 * G * H)
            print(f"{sim.time:>6.2f} {sp.max() / math.sqrt(G * H):>15.2e} {np.sqrt(np.mean(sp ** 2)):>11.2e} "
                  f"{1e3 * (x[:, 2].mean() - x0):>+9.3f} {l2:>7.2%} {its[-1]:>5}", flush=True)
    print(f"  max |v| / sqrt(gH) after 5 sqrt(H/g): {late / math.sqrt(G * H):.2e}; iterations per step "
          f"{np.mean(its):.1f}; {time.perf_counter() - t0:.0f} s")
    return late / math.sqrt(G * H)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=20)
    ap.add_argument("--time", type=float, default=3.0, help="simulated time [s]")
    ap.add_argument("--dt", type=float, default=4e-3, help="fixed step [s]")
    ap.add_argument("--walls", action="store_true", help="closed tank (default: periodic across x and y)")
    ap.add_argument("--eta", type=float, default=1e-5)
    ap.add_argument("--det-min", type=float, default=0.05,
                    help="det M_i below which the sum form is used and the filter is off (default 0.05)")
    ap.add_argument("--no-default", action="store_true", help="skip the run with the package's solver")
    a = ap.parse_args(argv)
    sim = tank(a.layers, a.walls, a.dt)
    run(sim, a.time, lambda k: prototype_step(sim, a.dt, k, a.eta, 3000, a.det_min), "prototype")
    if not a.no_default:
        ref = tank(a.layers, a.walls, a.dt)
        run(ref, a.time, lambda k: ref.step().pressure_iterations, "package defaults (same step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
