"""Cost of the density solve's settings on a flow: the defaults against the at-rest settings.

    python benchmarks/pressure_settings.py                       # default dam break to 0.5 s
    python benchmarks/pressure_settings.py --scene paper/ball-pool-non-newtonian --end 0.1 --rounds 1

Runs the scene three ways, in alternating rounds (this machine's speed drifts between runs
minutes apart): at the defaults; with the at-rest settings of docs/method.md
(``warm_start = true``, ``warm_start_factor = 0.9``, ``eta = 1e-4``) and the divergence solve
at the same tolerance; and with them and ``divergence_eta = 1e-3``. Printed per run: ms per
step over the steps after the first five (2 threads), density and divergence iterations a
step, and the worst compression of any step. Nothing is asserted.
"""

import argparse
import sys
import time

import numpy as np

from rheosph import Simulation, load_scene

AT_REST = ["pressure.warm_start=true", "pressure.warm_start_factor=0.9", "pressure.eta=1e-4"]
SETTINGS = {
    "defaults": [],
    "at rest": AT_REST,
    "at rest, divergence_eta 1e-3": AT_REST + ["pressure.divergence_eta=1e-3"],
}


def measure(scene: str, end: float, overrides: list[str]) -> dict:
    sim = Simulation(load_scene(scene, overrides=[f"time.end={end!r}"] + overrides), threads=2)
    sim.run(max_steps=5)  # Numba's cache load and the thread trial stay out of the timing
    first = sim.step_count
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    st = sim.stats[first:]
    return dict(steps=len(st), ms=1e3 * wall / max(len(st), 1),
                density=float(np.mean([s.pressure_iterations for s in st])),
                density_max=max(s.pressure_iterations for s in st),
                divergence=float(np.mean([s.divergence_iterations for s in st])),
                worst=max(s.density_error_max for s in st))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="default")
    ap.add_argument("--end", type=float, default=0.5, help="simulated time [s]")
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args(argv)
    print(f"{'settings':30s} {'steps':>5} {'ms/step':>7} {'density its (max)':>17} {'divergence its':>14} "
          f"{'worst compression':>17}")
    for _ in range(a.rounds):
        for label, overrides in SETTINGS.items():
            r = measure(a.scene, a.end, overrides)
            print(f"{label:30s} {r['steps']:>5} {r['ms']:>7.1f} {r['density']:>10.2f} ({r['density_max']:>3}) "
                  f"{r['divergence']:>14.2f} {r['worst']:>17.2e}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
