"""Channel-flow validation: steady plane Poiseuille flow of a Newtonian, a power-law and a
Carreau-Yasuda fluid at three resolutions, against the references of tests/test_viscosity.py.

    python benchmarks/validate.py               # 10, 20, 40 layers across the channel
    python benchmarks/validate.py --layers 5 10 20 --set viscosity.normalisation=lattice

Prints the L2 and the largest error of the layer-averaged velocity relative to the peak
velocity at the end, the observed order of convergence of the L2 error between successive
resolutions, and the L2 error's mean and range over the last 40 % of the run (every fifth
step): how much of the end's figure is the step it happens to land on.
"""

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np  # noqa: E402

from rheosph import Simulation  # noqa: E402
from test_viscosity import CASES, channel, layer_profile, steady_reference  # noqa: E402


def _errors(sim, rheology, g, refs) -> tuple:
    """(L2, largest) error of the layer-averaged velocity over the reference's peak, now
    (``refs``: the reference profiles already computed, by layer centres)."""
    z, u = layer_profile(sim)
    key = tuple(z)
    if key not in refs:
        refs[key] = steady_reference(rheology, g, z)
    ref = refs[key]
    return float(np.sqrt(np.mean((u - ref) ** 2)) / ref.max()), float(np.abs(u - ref).max() / ref.max())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, nargs="+", default=[10, 20, 40])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene override")
    args = ap.parse_args(argv)
    print(f"{'fluid':<16} {'layers':>6} {'particles':>9} {'L2/peak':>9} {'max/peak':>9} {'order':>6} {'CG its/step':>11} "
          f"{'s':>6}  {'L2 last 40 %: mean [min, max]':>30}")
    for name, (rheology, g, end) in CASES.items():
        prev = None
        for n in args.layers:
            t0 = time.perf_counter()
            sim = Simulation(channel(n, rheology, g, end, overrides=args.set))
            late, refs = [], {}

            def sample(sim, st, late=late, rheology=rheology, g=g, end=end, refs=refs):
                if sim.time >= 0.6 * end and sim.step_count % 5 == 0:
                    late.append(_errors(sim, rheology, g, refs)[0])

            sim.run(callbacks=[sample])
            err, worst = _errors(sim, rheology, g, refs)
            order = "" if prev is None else f"{math.log(prev[1] / err) / math.log(n / prev[0]):6.2f}"
            its = np.mean([st.viscosity_iterations for st in sim.stats])
            print(f"{name:<16} {n:>6} {sim.particles.n:>9} {err:>9.4f} {worst:>9.4f} {order:>6} {its:>11.1f} "
                  f"{time.perf_counter() - t0:>6.1f}  {np.mean(late):>12.4f} [{min(late):.4f}, {max(late):.4f}]",
                  flush=True)
            prev = (n, err)
    return 0


if __name__ == "__main__":
    sys.exit(main())
