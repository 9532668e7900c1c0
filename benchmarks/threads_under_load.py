"""Step time on 1 and 2 threads, and with rheosph's thread tuner, with and without another
process busy on one core.

    python benchmarks/threads_under_load.py                 # default scene at 0.02 m, 40 steps
    python benchmarks/threads_under_load.py --spacing 0.015 --steps 60

Each configuration runs in its own process (the OpenMP runtime reads its variables once,
when it loads): 1 thread; 2 threads fixed (``Simulation(threads=2)``) with libgomp's default
wait (idle threads spin a while, then sleep); the same with OMP_WAIT_POLICY=PASSIVE (idle
threads sleep at once: rheosph's default before the tuner); 2 threads on Numba's workqueue
layer; and rheosph's default, ``threads="auto"`` (``rheosph.threads.ThreadTuner``: it times
steps on 2 threads and on 1 and runs on the faster; its trial steps are in the average).
Then the same with a busy-loop process started on the side ("loaded"). The first step
(compiling or loading the cache) is not timed. Prints ms per step and, for auto, the count
it chose; run it on an otherwise idle machine.
"""

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys

CHILD = r"""
import json, sys, time
import numba
from rheosph import Simulation, load_scene
threads = sys.argv[3] if sys.argv[3] == "auto" else int(sys.argv[3])
sim = Simulation(load_scene("default", overrides=[f"particles.spacing={sys.argv[1]}"]), threads=threads)
sim.step()
t0 = time.perf_counter()
for _ in range(int(sys.argv[2])):
    sim.step()
print(json.dumps({"ms": 1e3 * (time.perf_counter() - t0) / int(sys.argv[2]), "n": int(sim.particles.n),
                  "layer": numba.threading_layer(), "chosen": [c[1] for c in sim.threads.choices]}))
"""

CONFIGS = [
    ("1 thread", {"NUMBA_NUM_THREADS": "1"}, "1"),
    ("2 threads", {"NUMBA_NUM_THREADS": "2"}, "2"),
    ("2 threads, OMP PASSIVE", {"NUMBA_NUM_THREADS": "2", "OMP_WAIT_POLICY": "PASSIVE"}, "2"),
    ("2 threads, workqueue", {"NUMBA_NUM_THREADS": "2", "NUMBA_THREADING_LAYER": "workqueue"}, "2"),
    ("auto (default)", {"NUMBA_NUM_THREADS": "2"}, "auto"),
]


def _burn():
    while True:
        pass


def run(spacing, steps, extra, threads):
    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    env.update(extra)
    out = subprocess.run([sys.executable, "-c", CHILD, repr(spacing), str(steps), threads], env=env,
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--steps", type=int, default=40)
    a = ap.parse_args(argv)
    for load in ("idle", "loaded"):
        burner = mp.Process(target=_burn, daemon=True) if load == "loaded" else None
        if burner is not None:
            burner.start()
        try:
            for name, extra, threads in CONFIGS:
                r = run(a.spacing, a.steps, extra, threads)
                chose = f"  chose {r['chosen']}" if threads == "auto" else ""
                print(f"{load:>6}  {name:<24} {r['layer']:<9} {r['n']:>7} particles  {r['ms']:8.1f} ms/step{chose}",
                      flush=True)
        finally:
            if burner is not None:
                burner.terminate()
    return 0


if __name__ == "__main__":
    sys.exit(main())
