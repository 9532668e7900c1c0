"""Dam-break benchmark: cost per step, split by phase, memory and Numba warm-up.

Each size runs in its own process (clean peak RSS, cold start measured honestly):

    python benchmarks/dam_break.py                  # ~7k, 27k and 110k fluid particles
    python benchmarks/dam_break.py --sizes 7000 --steps 40

The scene is the default dam break (closed 1.2 x 0.4 x 0.8 m tank, 0.4 m water column)
with the spacing chosen for the requested fluid particle count. The first step (Numba
compilation, or loading its cache) is reported apart; the timed steps follow
``--skip`` untimed ones so that the column has started to fall.
"""

import argparse
import json
import resource
import subprocess
import sys
import time


def child(n_target: int, steps: int, skip: int, dt_per_spacing: float | None = None) -> dict:
    """One size in this process. ``dt_per_spacing`` [s/m]: a fixed dt = that * spacing
    instead of the scene's adaptive step."""
    import numpy as np

    from rheosph import Simulation, load_scene

    per_axis = round(n_target ** (1 / 3))
    spacing = 0.4 / per_axis
    overrides = [f"particles.spacing={spacing!r}", "time.end=100"]
    if dt_per_spacing is not None:
        overrides += ["time.mode=fixed", f"time.dt={round(dt_per_spacing * spacing, 9)!r}"]
    scene = load_scene("default", overrides=overrides)
    import numba

    t0 = time.perf_counter()
    # the steady cost on every thread of the pool: the tuner's trials (threads = "auto")
    # would put steps on one thread into the timed ones
    sim = Simulation(scene, threads=numba.config.NUMBA_NUM_THREADS)
    t_init = time.perf_counter() - t0
    t0 = time.perf_counter()
    sim.step()
    t_first = time.perf_counter() - t0
    for _ in range(skip):
        sim.step()
    first = len(sim.stats)
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - t0
    st = sim.stats[first:]
    phases = {ph: sum(s.timings.get(ph, 0.0) for s in st) / len(st) for ph in st[0].timings}
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: kB
    n = sim.particles.n
    return {
        "fluid": n,
        "boundary": sim.boundary.n,
        "spacing": spacing,
        "init_s": t_init,
        "first_step_s": t_first,
        "ms_per_step": 1e3 * wall / len(st),
        "particle_steps_per_s": n * len(st) / wall,
        "pressure_iterations": float(np.mean([s.pressure_iterations for s in st])),
        "divergence_iterations": float(np.mean([s.divergence_iterations for s in st])),
        "dt": float(np.mean([s.dt for s in st])),
        "phases_ms": {k: 1e3 * v for k, v in phases.items()},
        "peak_rss_mb": rss / 2**20,
        "bytes_per_particle": rss / n,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[7000, 27000, 110000])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--skip", type=int, default=20)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.steps, args.skip)))
        return 0
    rows = []
    for n in args.sizes:
        out = subprocess.run([sys.executable, __file__, "--child", str(n), "--steps", str(args.steps),
                              "--skip", str(args.skip)], capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    phases = list(rows[0]["phases_ms"])
    head = (f"{'fluid':>8} {'walls':>8} {'ms/step':>9} {'p-steps/s':>10} {'p-iter':>6} "
            + " ".join(f"{p[:9]:>9}" for p in phases)
            + f" {'RSS MB':>7} {'B/part':>7} {'1st step s':>10}")
    print(head)
    for r in rows:
        print(f"{r['fluid']:>8} {r['boundary']:>8} {r['ms_per_step']:>9.1f} {r['particle_steps_per_s']:>10.3g} "
              f"{r['pressure_iterations']:>6.2f} "
              + " ".join(f"{r['phases_ms'][p]:>9.1f}" for p in phases)
              + f" {r['peak_rss_mb']:>7.0f} {r['bytes_per_particle']:>7.0f} {r['first_step_s']:>10.2f}")
    print("phase columns: ms per step; RSS is the peak of the whole process (fluid + walls + Python)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
