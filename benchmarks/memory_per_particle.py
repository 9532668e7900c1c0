"""Peak memory of a run against its particle counts: the constants of rheosph.scene.checks.

Runs the default dam break for a few steps at several spacings (and in a large tank, where
the walls dominate), each in a fresh process, and prints the peak resident memory with the
fluid and boundary counts; a least-squares fit gives bytes per fluid and per boundary
particle. Usage: NUMBA_NUM_THREADS=1 python benchmarks/memory_per_particle.py
"""

import json
import subprocess
import sys

import numpy as np

CHILD = r"""
import json, resource, sys
import rheosph
sim = rheosph.Simulation(rheosph.load_scene("default", sys.argv[1:]))
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
for _ in range(10):
    sim.step()
print(json.dumps({"nf": sim.particles.n, "nb": sim.boundary.n,
                  "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))
"""

CASES = [
    ["particles.spacing=0.01"],
    ["particles.spacing=0.0075"],
    ["particles.spacing=0.00625"],
    ["particles.spacing=0.00625", "boundary.0.max=[2.4, 0.8, 0.8]", "fluid.0.max=[0.2, 0.2, 0.2]"],
]


def main():
    rows = []
    for args in CASES:
        out = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{' '.join(args):70s} fluid {r['nf']:8d} boundary {r['nb']:8d} peak {r['peak'] / 2**20:8.1f} MiB")
    a = np.array([[r["nf"], r["nb"], 1.0] for r in rows])
    b = np.array([r["peak"] for r in rows], dtype=float)
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    print(f"fit: {coef[0]:.0f} B per fluid particle, {coef[1]:.0f} B per boundary particle, "
          f"{coef[2] / 2**20:.0f} MiB fixed")


if __name__ == "__main__":
    main()
