"""Water at rest in a tank (issue 12's acceptance figures), at the default settings.

    python benchmarks/tank_at_rest.py                   # 30 and 45 layers, water
    python benchmarks/tank_at_rest.py --layers 30 --set particles.kernel=wendland_c2
    python benchmarks/tank_at_rest.py --layers 30 --fluid table3     # or bingham

A tank of water 1 m deep and 0.4 m wide (nu = 1e-6 m^2/s) starts at rest on the lattice and
is held for 20 sqrt(H/g). Printed per resolution, against the issue's bounds:
max |v| / sqrt(gH) after 5 sqrt(H/g) (bound 1e-3), the mean kinetic energy over the last
sqrt(H/g) over its mean over the first sqrt(H/g) after 5 sqrt(H/g) (no growth: <= 1; the
column "KE end/5T"), the L2 error of the interior pressure relative to
rho g H (particles more than one support from walls and surface; bound 1 %), the worst
error of the floor pressure over the whole floor (probes sampled with the kernel, fluid and
wall particles; bound 1 %), both averaged over every 20th full step after 5 sqrt(H/g), the
worst density error over eta (bound 3) and the pressure iterations per step (mean and max). Nothing is asserted here: the test suite holds the
bounds that pass.
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from rheosph import Simulation  # noqa: E402
from rheosph.probes import sample  # noqa: E402
from test_hydrostatic import (G, RHO0, TANK_FLUIDS as FLUIDS, TANK_H as H, TANK_W as W,  # noqa: E402
                             tank_at_rest_scene, tank_interior)


#: ``--set`` override that makes the tank periodic across x and y (the floor its only wall)
PERIODIC_SIDES = (f"domain={{min = [0, 0, -0.3], max = [{W}, {W}, {H + 0.5}], "
                  "periodic = [true, true, false]}")


def scene(layers, overrides, fluid="water"):
    return tank_at_rest_scene(layers, fluid, overrides)


def pressure_errors(sim):
    """(interior L2, worst floor error) of the pressure, relative to rho g H."""
    p, h = sim.particles, sim.h
    x = p.x
    inner = tank_interior(x, h)
    ref = RHO0 * G * (H - x[inner, 2])
    l2 = float(np.sqrt(np.mean((p.p[inner] - ref) ** 2)) / (RHO0 * G * H))
    g = (np.arange(12) + 0.5) * W / 12
    pts = np.array([[a, b, 0.0] for a in g for b in g])
    floor = sample(pts, x, p.p, sim.mass / p.rho, h, sim.scene.particles.kernel,
                   xb=sim.boundary.x, values_b=sim.boundary.p, volume_b=sim.boundary.volume)
    return l2, float(np.nanmax(np.abs(floor - RHO0 * G * H)) / (RHO0 * G * H))


def kinetic_energy_growth(samples, window):
    """Mean kinetic energy over the last ``window`` seconds of ``samples`` ((t, KE) pairs) over
    its mean over the first ``window`` seconds: means, because a fluid at rest keeps a
    kinetic energy that changes several times over from one step to the next."""
    t, ke = np.array(samples).T
    first, last = ke[t <= t[0] + window], ke[t >= t[-1] - window]
    return float(np.mean(last) / np.mean(first)) if np.mean(first) > 0 else float("nan")


def measure(layers, overrides, fluid="water"):
    sim = Simulation(scene(layers, overrides, fluid))
    t_settle = 5 * math.sqrt(H / G)
    rec = {"vmax": 0.0, "ke": [], "p": []}

    def watch(sim, st):
        if sim.time >= t_settle:
            rec["vmax"] = max(rec["vmax"], float(np.linalg.norm(sim.particles.v, axis=1).max()))
            rec["ke"].append((sim.time, st.kinetic_energy))
            # the pressure every 20 steps, from full steps only (the last step, cut to reach
            # time.end, gave a pressure 3-5 points worse: the solve's share depends on dt)
            if len(sim.stats) % 20 == 0 and st.dt >= 0.99 * sim.stats[-2].dt:
                rec["p"].append(pressure_errors(sim))

    t0 = time.perf_counter()
    sim.run(callbacks=[watch])
    wall = time.perf_counter() - t0
    p = sim.particles
    l2, floor_err = np.mean(rec["p"], axis=0)
    eta = sim.scene.pressure.eta
    its = [st.pressure_iterations for st in sim.stats]
    return dict(layers=layers, n=p.n, vmax=rec["vmax"] / math.sqrt(G * H),
                ke=kinetic_energy_growth(rec["ke"], math.sqrt(H / G)),
                l2=l2, floor=floor_err, rho=max(st.density_error_max for st in sim.stats) / eta,
                its=(float(np.mean(its)), max(its)), wall=wall)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, nargs="+", default=[30, 45])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--fluid", choices=sorted(FLUIDS), default="water")
    a = ap.parse_args(argv)
    print(f"{'layers':>6} {'fluid':>7} {'vmax/sqrt(gH)':>13} {'KE end/5T':>9} {'p L2':>7} {'floor':>7} "
          f"{'rho/eta':>7} {'its mean/max':>12} {'s':>6}")
    for n in a.layers:
        r = measure(n, a.set, a.fluid)
        print(f"{r['layers']:>6} {r['n']:>7} {r['vmax']:>13.2e} {r['ke']:>9.2f} {r['l2']:>7.2%} {r['floor']:>7.2%} "
              f"{r['rho']:>7.2f} {r['its'][0]:>6.1f}/{r['its'][1]:<5} {r['wall']:>6.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
