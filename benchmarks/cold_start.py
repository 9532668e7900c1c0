"""Start-up on a fresh install: import, set-up, first and second step with an empty Numba cache.

    python benchmarks/cold_start.py                          # default scene and the implicit column
    python benchmarks/cold_start.py --scenes default --repeats 2
    python benchmarks/cold_start.py --no-worker              # RHEOSPH_COMPILE_WORKER=0

Each run is a fresh process with its own empty ``NUMBA_CACHE_DIR`` (the package's own cache
folders are not touched), then a second process on the now warm cache. Printed per run, in
seconds: the import of rheosph, ``Simulation(scene)`` (the set-up, and on a cold cache the
compiling of the scene's kernels by other processes, ``rheosph.warmup``), the first and the
second step, and the time from the import to the end of the first step. Nothing is asserted.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import rheosph
from rheosph import Simulation, load_scene
t1 = time.perf_counter()
sim = Simulation(load_scene(sys.argv[1]))
t2 = time.perf_counter()
sim.step()
t3 = time.perf_counter()
sim.step()
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "setup": t2 - t1, "first": t3 - t2, "second": t4 - t3, "to_first": t3 - t0}))
"""


def run(scene, cache, worker):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if not worker:
        env["RHEOSPH_COMPILE_WORKER"] = "0"
    out = subprocess.run([sys.executable, "-c", CHILD, scene], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["default", "paper/water-column-implicit"])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--no-worker", action="store_true", help="compile in the run's own process")
    a = ap.parse_args(argv)
    print(f"{'scene':<30} {'cache':<5} {'import':>7} {'set-up':>7} {'first':>7} {'second':>7} {'to first':>9}")
    for _ in range(a.repeats):
        for scene in a.scenes:
            with tempfile.TemporaryDirectory() as cache:
                for state in ("cold", "warm"):
                    r = run(scene, cache, not a.no_worker)
                    print(f"{scene:<30} {state:<5} {r['import']:>7.1f} {r['setup']:>7.1f} {r['first']:>7.2f} "
                          f"{r['second']:>7.2f} {r['to_first']:>9.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
