"""Scaling of the dam break from 7k to 1M fluid particles: time per step and memory.

    python benchmarks/scaling.py                        # 19^3 ... 100^3, writes docs/scaling.png
    python benchmarks/scaling.py --k 19 30 --steps 5 --plot /tmp/s.png

The scene is the default dam break (closed 1.2 x 0.4 x 0.8 m tank, 0.4 m cube of water)
with k^3 fluid particles and a fixed dt = spacing / (10 m/s), as in
``compare_splishsplash.py``. Each size runs in its own process (so its peak RSS is its
own): ``--skip`` untimed steps, then ``--steps`` timed ones. Printed per size: fluid and
wall particles, ms per step, ns per particle-step, pressure and divergence iterations,
peak RSS and bytes per fluid particle, the first step (Numba cache load) and the set-up.
The plot (``--plot``, skipped with ``--no-plot``) shows ms per step and peak RSS against N on log-log
axes with the linear ideal through the smallest size.
"""

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import dam_break  # noqa: E402


def child(k: int, steps: int, skip: int) -> dict:
    """``dam_break.child`` at k^3 particles with dt = spacing / (10 m/s)."""
    r = dam_break.child(k ** 3, steps, skip, dt_per_spacing=0.1)
    r["k"] = k
    r["walls"] = r.pop("boundary")
    r["ns_per_particle_step"] = 1e6 * r["ms_per_step"] / r["fluid"]
    return r


def plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    n = np.array([r["fluid"] for r in rows], float)
    ms = np.array([r["ms_per_step"] for r in rows])
    rss = np.array([r["peak_rss_mb"] for r in rows])
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
    ax[0].loglog(n, ms, "o-", label="rheosph, ms per step")
    ax[0].loglog(n, ms[0] * n / n[0], "k--", lw=1, label="linear ideal")
    ax[0].loglog(n, 1.3 ** np.log10(n / n[0]) * ms[0] * n / n[0], "k:", lw=1, label="1.3x per decade")
    ax[0].set_xlabel("fluid particles")
    ax[0].set_ylabel("wall-clock ms per step (2 cores)")
    ax[0].legend()
    ax[0].grid(True, which="both", alpha=0.3)
    ax[1].loglog(n, rss, "o-", label="peak RSS [MB]")
    ax[1].loglog(n, n * 1024 / 2**20, "k--", lw=1, label="1 KB per particle")
    ax[1].set_xlabel("fluid particles")
    ax[1].set_ylabel("MB")
    ax[1].legend()
    ax[1].grid(True, which="both", alpha=0.3)
    fig.suptitle("Dam break, dt = spacing / (10 m/s): cost and memory against N")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--k", type=int, nargs="+", default=[19, 30, 48, 76, 100], help="particles per axis")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--skip", type=int, default=5)
    ap.add_argument("--plot", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "scaling.png")
    ap.add_argument("--no-plot", action="store_true", help="print the table only")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child, args.steps, args.skip)))
        return 0
    rows = []
    print(f"{'fluid':>9} {'walls':>8} {'ms/step':>9} {'ns/p-step':>9} {'p-it':>5} {'d-it':>5} "
          f"{'RSS MB':>7} {'B/p':>6} {'first s':>7} {'init s':>6}")
    for k in args.k:
        out = subprocess.run([sys.executable, __file__, "--child", str(k), "--steps", str(args.steps),
                              "--skip", str(args.skip)], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr[-3000:], file=sys.stderr)
            return 1
        r = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(r)
        print(f"{r['fluid']:>9,} {r['walls']:>8,} {r['ms_per_step']:>9.1f} {r['ns_per_particle_step']:>9.0f} "
              f"{r['pressure_iterations']:>5.2f} {r['divergence_iterations']:>5.2f} "
              f"{r['peak_rss_mb']:>7.0f} {r['bytes_per_particle']:>6.0f} {r['first_step_s']:>7.2f} "
              f"{r['init_s']:>6.1f}", flush=True)
    import math
    for a, b in zip(rows, rows[1:]):
        decades = math.log10(b["fluid"] / a["fluid"])
        growth = (b["ms_per_step"] / a["ms_per_step"]) / (b["fluid"] / a["fluid"])
        per_decade = growth ** (1.0 / decades)
        print(f"{a['fluid']:>9,} -> {b['fluid']:>9,}: cost per step {per_decade:.2f}x the linear ideal per decade")
    if not args.no_plot:
        plot(rows, args.plot)
        print(f"plot: {args.plot}")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
