"""Per-kernel wall time of rheosph's step on a comparison scene.

    python benchmarks/profile_kernels.py column-cy --warmup 500 --steps 300
    NUMBA_NUM_THREADS=1 python benchmarks/profile_kernels.py dam-visc-27k --warmup 5 --steps 10

Runs the scene of ``compare_splishsplash.py`` (same overrides: fixed dt, eta 1e-3, at least
1 divergence iteration, rheosph's default viscosity tolerance) for ``--warmup`` steps, so
that Numba has compiled or loaded every kernel, then wraps each Numba dispatcher that a
``rheosph`` module holds as a global (the kernels the step calls from Python) in a timer
and times ``--steps`` steps. Prints the StepStats phases and each kernel's milliseconds
and calls per step. A kernel's time includes its dispatch; the timer costs about a
microsecond a call. Nothing is asserted.
"""

import argparse
import collections
import importlib
import pkgutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import compare_splishsplash as C  # noqa: E402


def _timed(key, f, acc, cnt):
    def wrapper(*a, **k):
        t = time.perf_counter()
        r = f(*a, **k)
        acc[key] += time.perf_counter() - t
        cnt[key] += 1
        return r
    return wrapper


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", choices=list(C.SCENES))
    ap.add_argument("--warmup", type=int, default=100, help="untimed steps first")
    ap.add_argument("--steps", type=int, default=100, help="timed steps")
    ap.add_argument("--top", type=int, default=25)
    args = ap.parse_args(argv)

    import numba
    from numba.core.registry import CPUDispatcher

    import rheosph

    # every thread of the pool, fixed: the tuner's trials (threads = "auto") would mix counts
    sim = C.timing_simulation(C.SCENES[args.scene])
    for _ in range(args.warmup):
        sim.step()
    acc, cnt = collections.defaultdict(float), collections.Counter()
    skip = ("cli", "render", "surface", "sweep", ".io")
    for info in pkgutil.walk_packages(rheosph.__path__, "rheosph."):
        if any(x in info.name for x in skip):
            continue
        try:
            mod = importlib.import_module(info.name)
        except ImportError:
            continue
        for name, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher):
                setattr(mod, name, _timed(f"{info.name[len('rheosph.'):]}.{name}", obj, acc, cnt))
    first = len(sim.stats)
    t0 = time.perf_counter()
    for _ in range(args.steps):
        sim.step()
    wall = time.perf_counter() - t0
    st, n = sim.stats[first:], args.steps
    phases = collections.defaultdict(float)
    for s in st:
        for k, v in s.timings.items():
            phases[k] += v
    print(f"{args.scene}: steps {first + 1}-{first + n}, {1e3 * wall / n:.1f} ms/step, {numba.get_num_threads()} threads")
    print("phases [ms/step]: " + ", ".join(f"{k} {1e3 * v / n:.1f}" for k, v in phases.items()))
    print("iterations/step: " + ", ".join(
        f"{a.split('_')[0]} {sum(getattr(s, a) for s in st) / n:.2f}"
        for a in ("pressure_iterations", "divergence_iterations", "viscosity_iterations")))
    print(f"kernels [ms/step, calls/step] (sum {1e3 * sum(acc.values()) / n:.1f} ms/step):")
    for k, v in sorted(acc.items(), key=lambda kv: -kv[1])[:args.top]:
        print(f"  {1e3 * v / n:8.2f}  {cnt[k] / n:6.1f}  {k}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
