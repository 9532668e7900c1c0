"""Reproduce the paper's Table 3: the rows run at the paper's settings, side by side with
the paper's reported compute time per frame (a frame is 1/16 s of simulated time).

    python benchmarks/paper_table3.py                  # the paper's two seconds per row
    python benchmarks/paper_table3.py --seconds 0.75   # shorter (docs/paper.md used this)

Each row runs for ``--seconds`` of simulated time (row 4b, explicit at dt = 2.5e-6 s, for
1/100 of that) and the time per frame is extrapolated linearly from it; the output says so.
The paper's times are for a 4-core 3.5 GHz CPU; ours for this machine (see --help output).
"""

import argparse
import os
import sys
import time

import numpy as np

from rheosph import Simulation, SimulationError, load_scene

FRAME = 1.0 / 16.0  # s of simulated time per frame (the paper: 32 frames for 2 s)

#: figure, scene, paper's (mu0, mu_inf, K, alpha, n), dt [s], paper's t_total [s per frame]
ROWS = [
    ("4a", "paper/water-column-newtonian", ("-", 0.2, "-", "-", 1), 3.0e-4, 40.8),
    ("4b", "paper/water-column-explicit-fine", (2, 0.2, 1, 0.5, -0.5), 2.5e-6, 53.3),
    ("4c", "paper/water-column-explicit", (2, 0.2, 1, 0.5, -0.5), 3.0e-4, None),
    ("4d", "paper/water-column-implicit", (2, 0.2, 1, 0.5, -0.5), 3.0e-4, 83.4),
    ("5a", "paper/ball-pool-newtonian", ("-", 0.2, "-", "-", 1), 6.0e-4, 178.0),
    ("5b", "paper/ball-pool-non-newtonian", (0.2, 2, 1, 0.5, -0.5), 6.0e-4, 216.0),
]


def run_row(scene_name, seconds):
    scene = load_scene(scene_name, overrides=[f"time.end={seconds!r}"])
    sim = Simulation(scene)
    sim.step()  # warm-up (Numba cache load), not timed
    t0 = time.perf_counter()
    status = "stable"
    try:
        sim.run(until=seconds)
    except SimulationError as exc:
        status = f"unstable at t = {exc.time:.3g} s ({exc.cause.split(':')[0]})"
    wall = time.perf_counter() - t0
    st = sim.stats[1:]
    simulated = max(sim.time - sim.stats[0].t, 1e-12)
    return {
        "n": sim.particles.n,
        "steps": len(st),
        "wall": wall,
        "s_per_sim_s": wall / simulated,
        "s_per_frame": wall / simulated * FRAME,
        "p_its": float(np.mean([s.pressure_iterations for s in st])) if st else 0.0,
        "v_its": float(np.mean([s.viscosity_iterations for s in st])) if st else 0.0,
        "status": status,
        "simulated": simulated,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0,
                    help="simulated seconds per row (4b: 1/100 of it); default: the paper's 2 s")
    ap.add_argument("--rows", nargs="+", default=[r[0] for r in ROWS])
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} cores; each row simulated for {args.seconds:g} s "
          f"(4b: {args.seconds / 100:g} s), seconds per frame extrapolated linearly")
    print(f"{'Fig':<4} {'mu0':>4} {'mu_inf':>6} {'K':>3} {'alpha':>5} {'n':>5} {'dt [s]':>8} "
          f"{'paper s/frame':>13} {'rheosph s/frame':>15} {'s per sim s':>11} {'particles':>9} "
          f"{'steps':>6} {'p-its':>6} {'v-its':>6}  status")
    for fig, scene, (mu0, mu_inf, K, alpha, n), dt, paper in ROWS:
        if fig not in args.rows:
            continue
        seconds = args.seconds / 100 if fig == "4b" else args.seconds
        r = run_row(scene, seconds)
        paper_s = "-" if paper is None else f"{paper:.1f}"
        ours = f"{r['s_per_frame']:.1f}" if r["status"] == "stable" else "-"
        print(f"{fig:<4} {mu0!s:>4} {mu_inf!s:>6} {K!s:>3} {alpha!s:>5} {n!s:>5} {dt:>8.1e} {paper_s:>13} "
              f"{ours:>15} {r['s_per_sim_s']:>11.1f} {r['n']:>9} {r['steps']:>6} {r['p_its']:>6.2f} "
              f"{r['v_its']:>6.1f}  {r['status']} (over {r['simulated']:.3g} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
