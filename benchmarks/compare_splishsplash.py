"""rheosph against SPlisHSPlasH on the same scenes, measured side by side.

    python benchmarks/compare_splishsplash.py                       # every scene, A B A B
    python benchmarks/compare_splishsplash.py --scenes dam-27k --repeats 3
    python benchmarks/compare_splishsplash.py --json out.json       # also keep the raw runs

SPlisHSPlasH runs from its own virtual environment (see ``_splash.py``; install it with
``python3 -m venv /tmp/splash-venv && /tmp/splash-venv/bin/pip install pysplishsplash``).
Each run is a fresh process; the runs alternate, rheosph then SPlisHSPlasH, ``--repeats``
times (A B A B), and the table gives the medians. Both codes use every core (OpenMP /
Numba threads), the same box, lattice, particle count, fixed time step, kernel support
(2 spacings), rest density, and the same density tolerances: the average density error
of the pressure solve and the average density change per step of the divergence solve
are both bounded by ``--eta`` (SPlisHSPlasH's maxError = maxErrorV = 100 eta percent),
with SPlisHSPlasH's iteration bounds: at least 2 pressure iterations and at least
``--divergence-min-iterations`` (1, SPlisHSPlasH's fixed minimum; rheosph's default is 2)
divergence iterations; the implicit viscosity solves (the column scenes) stop
at the same relative CG residual ``--viscosity-tolerance`` (default 0.01, SPlisHSPlasH's
viscoMaxError default; rheosph's own default is 1e-6). The time per step is wall-clock over steps 2..n
(the first step, Numba's cache load or SPlisHSPlasH's boundary set-up, is left out and
reported by ``benchmarks/dam_break.py``); peak RSS is the run's own process.

Scenes:

* ``column-newtonian``: the paper's falling water column (13,671 particles, 0.05 m,
  dt = 3e-4 s, closed 6 m box), Newtonian nu = 0.2 m^2/s with an implicit viscosity solve
  in both codes (rheosph's; SPlisHSPlasH's Weiler 2018 with the same wall viscosity).
* ``column-cy``: the same column with the paper's Table 3 Carreau-Yasuda fluid and
  rheosph's implicit non-Newtonian solve. SPlisHSPlasH has no non-Newtonian model (2.19),
  so its run is Newtonian Weiler 2018 at nu = 0.2 m^2/s (mu_inf, the fluid's lowest
  viscosity: the cheapest solve for SPlisHSPlasH) ...
* ``column-cy-mu0``: ... or at nu = 2 m^2/s (mu0, the viscosity of the fluid at rest).
* ``dam-27k``, ``dam-110k``: the default dam break (closed 1.2 x 0.4 x 0.8 m tank, 0.4 m
  cube of water) at 30^3 and 48^3 particles, dt = spacing / (10 m/s), water
  (nu = 1e-6 m^2/s, explicit: rheosph's pair Laplacian, SPlisHSPlasH's standard viscosity).

The ratio is rheosph's particle-steps per second over SPlisHSPlasH's.
"""

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _splash  # noqa: E402

COLUMN = dict(box=((0.0, 0.0, 0.0), (6.0, 6.0, 6.0)), fluid=((2.475, 2.475, 1.0), (3.525, 3.525, 2.55)),
              spacing=0.05, dt=3e-4)


def _dam(k):
    s = 0.4 / k
    return dict(box=((0.0, 0.0, 0.0), (1.2, 0.4, 0.8)), fluid=((0.0, 0.0, 0.0), (0.4, 0.4, 0.4)), spacing=s,
                dt=round(s / 10.0, 9), rheosph="default",
                overrides=[f"particles.spacing={s!r}"],
                splash_viscosity=dict(viscosity=1e-6, viscosity_method=_splash.VISCOSITY_STANDARD))


def _weiler(nu):
    return dict(viscosity=nu, viscosity_method=_splash.VISCOSITY_WEILER2018, viscosity_boundary=nu)


SCENES = {
    "column-newtonian": dict(COLUMN, rheosph="paper/water-column-newtonian", overrides=[],
                             splash_viscosity=_weiler(0.2)),
    "column-cy": dict(COLUMN, rheosph="paper/water-column-implicit", overrides=[], splash_viscosity=_weiler(0.2)),
    "column-cy-mu0": dict(COLUMN, rheosph="paper/water-column-implicit", overrides=[],
                          splash_viscosity=_weiler(2.0)),
    "dam-27k": _dam(30),
    "dam-110k": _dam(48),
}
DEFAULT_SCENES = ["column-newtonian", "column-cy", "column-cy-mu0", "dam-27k", "dam-110k"]
#: simulated seconds per run: the column falls for 0.45 s and then spreads on the floor
DEFAULT_UNTIL = {"column": 0.75, "dam": 0.3}


# ----------------------------------------------------------------------------- rheosph child

def rheosph_child(spec: dict, until: float, eta: float, viscosity_tolerance: float, div_min: int) -> dict:
    """Run one rheosph simulation in this process; return its measurements."""
    import numpy as np

    from rheosph import Simulation, load_scene

    overrides = list(spec["overrides"]) + [
        "time.mode=fixed", f"time.dt={spec['dt']!r}", f"time.end={until!r}", f"pressure.eta={eta!r}",
        "pressure.min_iterations=2", f"pressure.divergence_min_iterations={div_min}",
        f"viscosity.tolerance={viscosity_tolerance!r}"]
    sim = Simulation(load_scene(spec["rheosph"], overrides=overrides))
    t0 = time.perf_counter()
    sim.step()
    t1 = time.perf_counter()
    sim.run(until)
    t2 = time.perf_counter()
    st = sim.stats[1:]
    n = sim.particles.n
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    phases = {ph: 1e3 * float(np.mean([s.timings.get(ph, 0.0) for s in st])) for ph in st[0].timings}
    return {
        "n_fluid": n,
        "n_boundary": sim.boundary.n,
        "n_steps": len(sim.stats),
        "first_step_s": t1 - t0,
        "ms_per_step": 1e3 * (t2 - t1) / len(st),
        "pressure_iterations": float(np.mean([s.pressure_iterations for s in st])),
        "divergence_iterations": float(np.mean([s.divergence_iterations for s in st])),
        "viscosity_iterations": float(np.mean([s.viscosity_iterations for s in st])),
        "density_error_avg": float(np.mean([s.density_error_avg for s in st])),
        "phase_ms": phases,
        "max_rss_bytes": rss,
    }


def run_rheosph(spec_name: str, until: float, eta: float, viscosity_tolerance: float, div_min: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", spec_name, "--until", repr(until), "--eta", repr(eta),
                          "--viscosity-tolerance", repr(viscosity_tolerance), "--divergence-min-iterations",
                          str(div_min)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"rheosph run {spec_name} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def run_splash(spec: dict, until: float, eta: float, viscosity_tolerance: float, workdir: Path) -> dict:
    (lo, hi), (flo, fhi) = spec["box"], spec["fluid"]
    scene = _splash.scene_json(lo, hi, flo, fhi, spec["spacing"], spec["dt"], 100.0 * eta, 100.0 * eta,
                               visco_max_error=viscosity_tolerance, **spec["splash_viscosity"])
    r = _splash.run_splash(scene, until, workdir)
    if r["n_fluid"] != _splash.lattice_count(flo, fhi, spec["spacing"]):
        raise RuntimeError(f"SPlisHSPlasH made {r['n_fluid']} fluid particles")
    return {
        "n_fluid": r["n_fluid"],
        "n_boundary": r["n_boundary"],
        "n_steps": r["n_steps"],
        "first_step_s": r["wall_to_first_step_end_s"],
        "ms_per_step": r["wall_ms_per_step"],
        "pressure_iterations": r["pressure_iterations"],
        "divergence_iterations": r["divergence_iterations"],
        "viscosity_iterations": r["viscosity_iterations"],
        "phase_ms": r["phase_ms"],
        "max_rss_bytes": r["max_rss_bytes"],
    }


# ----------------------------------------------------------------------------- table

def _median(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(vals) if vals else None


def summarise(name: str, code: str, runs: list) -> dict:
    n = runs[0]["n_fluid"]
    ms = _median(runs, "ms_per_step")
    rss = _median(runs, "max_rss_bytes")
    return {
        "scene": name, "code": code, "fluid": n, "boundary": runs[0]["n_boundary"],
        "steps": runs[0]["n_steps"], "ms_per_step": ms, "all_ms_per_step": [r["ms_per_step"] for r in runs],
        "particle_steps_per_s": 1e3 * n / ms,
        "pressure_iterations": _median(runs, "pressure_iterations"),
        "divergence_iterations": _median(runs, "divergence_iterations"),
        "viscosity_iterations": _median(runs, "viscosity_iterations"),
        "peak_rss_mb": rss / 2**20, "bytes_per_particle": rss / n,
        "phase_ms": {k: statistics.median(r["phase_ms"].get(k, 0.0) for r in runs) for k in runs[0]["phase_ms"]},
    }


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def print_table(rows: list) -> None:
    head = (f"| scene | code | fluid | steps | ms/step | particle-steps/s | pressure its | divergence its "
            f"| viscosity its | peak RSS MB | B/particle | ratio |")
    print(head)
    print("|" + "---|" * 12)
    for r in rows:
        ratio = _f(r.get("ratio"), ".2f") if r["code"] == "rheosph" else ""
        print(f"| {r['scene']} | {r['code']} | {r['fluid']:,} | {r['steps']} | {r['ms_per_step']:.1f} "
              f"| {r['particle_steps_per_s']:.3g} | {_f(r['pressure_iterations'], '.2f')} "
              f"| {_f(r['divergence_iterations'], '.2f')} | {_f(r['viscosity_iterations'], '.2f')} "
              f"| {r['peak_rss_mb']:.0f} | {r['bytes_per_particle']:.0f} | {ratio} |")
    print()
    print("Per-phase medians [ms per step]:")
    for r in rows:
        phases = ", ".join(f"{k} {v:.1f}" for k, v in r["phase_ms"].items())
        print(f"  {r['scene']:<17} {r['code']:<13} {phases}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=DEFAULT_SCENES, choices=list(SCENES))
    ap.add_argument("--repeats", type=int, default=2, help="runs of each code per scene (alternating)")
    ap.add_argument("--until", type=float, help="simulated seconds per run (default: 0.75 column, 0.3 dam)")
    ap.add_argument("--eta", type=float, default=1e-3, help="density tolerance of both codes (relative)")
    ap.add_argument("--viscosity-tolerance", type=float, default=0.01,
                    help="relative CG residual of both implicit viscosity solves")
    ap.add_argument("--divergence-min-iterations", type=int, default=1,
                    help="rheosph's least divergence iterations (SPlisHSPlasH: 1; rheosph's default: 2)")
    ap.add_argument("--json", type=Path, help="write every run to this file")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(rheosph_child(SCENES[args.child], args.until, args.eta, args.viscosity_tolerance,
                                       args.divergence_min_iterations)))
        return 0
    try:
        _splash.splash_env(_splash.splash_python())
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows, raw = [], {}
    with tempfile.TemporaryDirectory(prefix="rheosph_vs_splash_") as tmp:
        for name in args.scenes:
            spec = SCENES[name]
            until = args.until or DEFAULT_UNTIL[name.split("-")[0]]
            runs = {"rheosph": [], "SPlisHSPlasH": []}
            for rep in range(args.repeats):
                runs["rheosph"].append(run_rheosph(name, until, args.eta, args.viscosity_tolerance,
                                                   args.divergence_min_iterations))
                runs["SPlisHSPlasH"].append(run_splash(spec, until, args.eta, args.viscosity_tolerance,
                                                       Path(tmp) / name))
                print(f"{name} round {rep + 1}: rheosph {runs['rheosph'][-1]['ms_per_step']:.1f} ms/step, "
                      f"SPlisHSPlasH {runs['SPlisHSPlasH'][-1]['ms_per_step']:.1f} ms/step", file=sys.stderr,
                      flush=True)
            a, b = summarise(name, "rheosph", runs["rheosph"]), summarise(name, "SPlisHSPlasH", runs["SPlisHSPlasH"])
            a["ratio"] = a["particle_steps_per_s"] / b["particle_steps_per_s"]
            rows += [a, b]
            raw[name] = runs
    print_table(rows)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "runs": raw}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
