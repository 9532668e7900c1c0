"""How far the paper's falling column spreads (docs/paper.md, Fig. 4a against 4d).

    python benchmarks/column_spread.py water-column-implicit 0.75,2.0
    python benchmarks/column_spread.py water-column-newtonian 0.75,2.0

Runs ``scenes/paper/<scene>.toml`` and prints, at each time [s], the radius within which 99 %
of the particles lie (from the column's initial axis), the highest particle and the mean CG
iterations per step. Nothing is asserted.
"""

import sys
import time
from pathlib import Path

import numpy as np

from rheosph import Simulation, load_scene


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    name, times = argv[0], [float(a) for a in argv[1].split(",")]
    sim = Simulation(load_scene(str(Path(__file__).resolve().parents[1] / "scenes" / "paper" / f"{name}.toml")))
    cx, cy = sim.particles.x[:, 0].mean(), sim.particles.x[:, 1].mean()
    t0 = time.perf_counter()
    for t in times:
        sim.run(until=t)
        x = sim.particles.x
        r = np.hypot(x[:, 0] - cx, x[:, 1] - cy)
        its = np.mean([st.viscosity_iterations for st in sim.stats])
        print(f"{name} t = {t} s: r99 {np.percentile(r, 99):.3f} m, highest {x[:, 2].max():.3f} m, "
              f"{sim.step_count} steps, {its:.2f} CG its/step, {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
