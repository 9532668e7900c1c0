"""rheosph against SPlisHSPlasH on the same scenes, measured side by side.

    python benchmarks/compare_splishsplash.py                       # every scene, 2 rounds
    python benchmarks/compare_splishsplash.py --scenes dam-visc-27k --repeats 3
    python benchmarks/compare_splishsplash.py --scenes dam-visc-110k --steps 40
    python benchmarks/compare_splishsplash.py --json out.json       # also keep the raw runs
    python benchmarks/compare_splishsplash.py --visco-sweep 1e-2 1e-3 1e-4 1e-5 --scenes column-cy
    python benchmarks/compare_splishsplash.py --scenes column-cy dam-visc-27k --steps column-cy=1001 \
        dam-visc-27k=31 --interleave column-cy=50 dam-visc-27k=5

SPlisHSPlasH runs from its own virtual environment (see ``_splash.py``; install it with
``python3 -m venv /tmp/splash-venv && /tmp/splash-venv/bin/pip install pysplishsplash``).

Configurations. SPlisHSPlasH runs in every configuration a user could pick for a scene:
boundary handling by Akinci et al. 2012 particles (``boundaryHandlingMethod`` 0) or
Bender et al. 2019 volume maps (2); 1 thread or every core (``OMP_NUM_THREADS``); on more
than one thread with OpenMP's default wait policy and with ``OMP_WAIT_POLICY=PASSIVE``.
rheosph runs on every core (``Simulation(threads=N)`` with N the pool: what its default,
``threads = "auto"``, settles on when the machine is idle, without the trial steps of
``rheosph.threads``) and on 1 thread (``NUMBA_NUM_THREADS=1``). Each run is a
fresh process; a round runs every configuration once, rheosph's interleaved with
SPlisHSPlasH's, the next round in the reverse order, ``--repeats`` rounds, and the table
gives the medians. The ratio is rheosph's particle-steps per second (default threads; and
on 1 thread) over the FASTEST SPlisHSPlasH configuration's (lowest median ms/step).

Both codes use the same box, lattice, particle count, fixed time step, kernel support
(2 spacings), rest density, and the same density tolerances: the average density error
of the pressure solve and the average density change per step of the divergence solve
are both bounded by ``--eta`` (SPlisHSPlasH's maxError = maxErrorV = 100 eta percent),
with SPlisHSPlasH's iteration bounds: at least 2 pressure iterations and at least
``--divergence-min-iterations`` (1, SPlisHSPlasH's fixed minimum; rheosph's default is 2)
divergence iterations. The implicit viscosity solves are resolved in both codes: rheosph
at its default tolerance (``viscosity.tolerance``, 1e-4; ``--viscosity-tolerance``
overrides it), SPlisHSPlasH's Weiler 2018 CG at ``--visco-max-error`` (default
:data:`VISCO_MAX_ERROR`, the loosest of 1e-2 ... 1e-5 at which the column's result no
longer changes by 1 %: ``--visco-sweep``, see docs/performance.md). The time per step is
wall-clock over steps 2..n (the first step, Numba's cache load or SPlisHSPlasH's boundary
set-up, is left out); peak RSS is the run's own process. SPlisHSPlasH's volume maps are
built once per scene and kept in ``--workdir`` (the 6 m column's takes about a minute).

Scenes:

* ``column-newtonian``: the paper's falling water column (13,671 particles, 0.05 m,
  dt = 3e-4 s, closed 6 m box), Newtonian nu = 0.2 m^2/s with an implicit viscosity solve
  in both codes (rheosph's; SPlisHSPlasH's Weiler 2018 with the same wall viscosity).
* ``column-cy``: the same column with the paper's Table 3 Carreau-Yasuda fluid and
  rheosph's implicit non-Newtonian solve. SPlisHSPlasH has no non-Newtonian model (2.19),
  so its run is Newtonian Weiler 2018 at nu = 0.2 m^2/s (mu_inf, the fluid's lowest
  viscosity: the cheapest solve for SPlisHSPlasH) ...
* ``column-cy-mu0``: ... or at nu = 2 m^2/s (mu0, the viscosity of the fluid at rest).
* ``dam-visc-27k``, ``dam-visc-110k``: the default dam break (closed 1.2 x 0.4 x 0.8 m
  tank, 0.4 m cube of fluid) at 30^3 and 48^3 particles, dt = spacing / (10 m/s), a
  viscous Newtonian fluid nu = 2 m^2/s with no-slip walls, implicit in both codes
  (rheosph's solve, SPlisHSPlasH's Weiler 2018 with viscosityBoundary = nu).
* ``dam-27k``, ``dam-110k``: the same dam breaks with water (nu = 1e-6 m^2/s, explicit:
  rheosph's pair Laplacian, SPlisHSPlasH's standard viscosity).

``--interleave K`` (or ``scene=K``, per scene) times the codes chunk by chunk instead of run by run: every
configuration (rheosph on every core and on 1 thread, each SPlisHSPlasH configuration)
starts in a process of its own, takes its first step and waits; a round then lets each run
its next K steps in turn (the order reversed every other round), each timing its own chunk
(rheosph through ``Simulation.run(max_steps=K)``, SPlisHSPlasH in its time-step callback,
which blocks on a pipe between chunks). The runs cover steps 2 .. 1 + K * (n - 1) // K of
the ``--steps`` n, the same stretch of the flow for every code, and the codes are timed
seconds apart rather than a minute or more: on this project's shared 2-core machines the
speed moves within minutes (docs/performance.md). It prints the medians over the chunks,
the ratio of the medians against the fastest SPlisHSPlasH configuration, and the median and
range of the rounds' own ratios; no per-phase times (SPlisHSPlasH's log is written at its
exit, which a chunked run skips).

``--rheosph-visco-sweep TOL ...`` does the same for rheosph alone (1 thread) at each
``viscosity.tolerance``, so that each code can be run at the loosest tolerance at which its
own answer has stopped changing.

``--visco-sweep TOL ...`` runs only SPlisHSPlasH (``--sweep-config``, default its
volume-map configuration on 1 thread) at each viscoMaxError and prints the fluid at the
end time (kinetic energy, highest particle, mean height, RMS horizontal radius) and its
change against the next tighter tolerance.
"""

import argparse
import json
import os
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
              spacing=0.05, dt=3e-4, geometry="column")

#: SPlisHSPlasH's Weiler 2018 CG tolerance (relative residual |r| / |b|) in the comparison:
#: the loosest of 1e-2, 1e-3, 1e-4, 1e-5 at which both columns' end state (t = 0.75 s:
#: kinetic energy, highest particle, mean height, RMS radius, furthest x) changed by less
#: than 1 % against the next tighter one (``--visco-sweep``, volume maps, 1 thread): at
#: nu = 0.2 m^2/s 1.17, 1.85, 0.43 % (1e-2, 1e-3, 1e-4); at nu = 2 m^2/s 2.65, 0.99, 0.16 %.
#: The viscous dam breaks use it too (not swept).
VISCO_MAX_ERROR = 1e-4


def _weiler(nu):
    return dict(viscosity=nu, viscosity_method=_splash.VISCOSITY_WEILER2018, viscosity_boundary=nu)


def _dam(k, nu=None):
    s = 0.4 / k
    spec = dict(box=((0.0, 0.0, 0.0), (1.2, 0.4, 0.8)), fluid=((0.0, 0.0, 0.0), (0.4, 0.4, 0.4)), spacing=s,
                geometry=f"dam{k}",
                dt=round(s / 10.0, 9), rheosph="default", overrides=[f"particles.spacing={s!r}"],
                splash_viscosity=dict(viscosity=1e-6, viscosity_method=_splash.VISCOSITY_STANDARD))
    if nu is not None:  # a viscous Newtonian fluid, implicit in both codes, no-slip walls
        spec["overrides"] += [f"material.viscosity={nu!r}", "viscosity.method=implicit", "viscosity.wall_friction=1.0"]
        spec["splash_viscosity"] = _weiler(nu)
    return spec


SCENES = {
    "column-newtonian": dict(COLUMN, rheosph="paper/water-column-newtonian", overrides=[],
                             splash_viscosity=_weiler(0.2)),
    "column-cy": dict(COLUMN, rheosph="paper/water-column-implicit", overrides=[], splash_viscosity=_weiler(0.2)),
    "column-cy-mu0": dict(COLUMN, rheosph="paper/water-column-implicit", overrides=[],
                          splash_viscosity=_weiler(2.0)),
    "dam-visc-27k": _dam(30, nu=2.0),
    "dam-visc-110k": _dam(48, nu=2.0),
    "dam-27k": _dam(30),
    "dam-110k": _dam(48),
}
DEFAULT_SCENES = ["column-cy", "column-cy-mu0", "column-newtonian", "dam-visc-27k", "dam-visc-110k"]
#: simulated seconds per run: the column falls for 0.45 s and then spreads on the floor
DEFAULT_UNTIL = {"column": 0.75, "dam": 0.3}
BOUNDARIES = {"akinci": _splash.BOUNDARY_AKINCI2012, "maps": _splash.BOUNDARY_BENDER2019}


def splash_configs(threads: list) -> dict:
    """name -> (boundaryHandlingMethod, OMP_NUM_THREADS, extra environment) for every
    configuration a user could pick: each boundary method, each thread count, and on more
    than one thread OpenMP's default wait policy (the variable removed) or PASSIVE."""
    out = {}
    for bname, method in BOUNDARIES.items():
        for t in threads:
            out[f"{bname}-{t}t"] = dict(boundary=method, threads=t, env={"OMP_WAIT_POLICY": None})
            if t > 1:
                out[f"{bname}-{t}t-passive"] = dict(boundary=method, threads=t, env={"OMP_WAIT_POLICY": "PASSIVE"})
    return out


def per_scene(items, name: str):
    """The integer that a list of ``N`` / ``scene=N`` items (``--steps``, ``--interleave``)
    gives scene ``name`` (the last that applies), or None."""
    out = None
    for item in items or []:
        key, _, value = item.rpartition("=")
        if key in ("", name):
            out = int(value)
    return out


def scene_until(name: str, args) -> float:
    """Simulated seconds of a run of ``name``: ``--steps`` (N for every scene, or
    scene=N) times the scene's dt, else ``--until``, else :data:`DEFAULT_UNTIL`."""
    steps = per_scene(args.steps, name)
    if steps:
        return steps * SCENES[name]["dt"]
    return args.until or DEFAULT_UNTIL[name.split("-")[0]]


def _final_rheosph(sim) -> dict:
    import numpy as np

    x, v = sim.particles.x, sim.particles.v
    c = x[:, :2].mean(axis=0)
    return {"kinetic_energy_J": float(sim.stats[-1].kinetic_energy), "max_height_m": float(x[:, 2].max()),
            "mean_height_m": float(x[:, 2].mean()),
            "rms_radius_m": float(np.sqrt(((x[:, :2] - c) ** 2).sum(axis=1).mean())),
            "max_x_m": float(x[:, 0].max()), "max_speed_m_s": float(np.sqrt((v * v).sum(axis=1)).max())}


# ----------------------------------------------------------------------------- rheosph child

def timing_simulation(spec: dict, until: float = 1000.0, eta: float = 1e-3, viscosity_tolerance=None,
                      div_min: int = 1):
    """The rheosph ``Simulation`` of comparison scene ``spec`` as the timings run it: fixed dt,
    density tolerance ``eta``, at least 2 density and ``div_min`` divergence iterations, to
    ``until`` [s], on every thread of the pool (also ``ab_turns.py``, ``profile_kernels.py``)."""
    import numba

    from rheosph import Simulation, load_scene

    overrides = list(spec["overrides"]) + [
        "time.mode=fixed", f"time.dt={spec['dt']!r}", f"time.end={until!r}", f"pressure.eta={eta!r}",
        "pressure.min_iterations=2", f"pressure.divergence_min_iterations={div_min}"]
    if viscosity_tolerance is not None:
        overrides.append(f"viscosity.tolerance={viscosity_tolerance!r}")
    # every thread of the pool, fixed, as each SPlisHSPlasH configuration is: the count that
    # threads = "auto" settles on when the machine is idle, without its trial steps
    return Simulation(load_scene(spec["rheosph"], overrides=overrides), threads=numba.config.NUMBA_NUM_THREADS)


def rheosph_child(spec: dict, until: float, eta: float, viscosity_tolerance, div_min: int) -> dict:
    """Run one rheosph simulation in this process; return its measurements."""
    import numba
    import numpy as np

    sim = timing_simulation(spec, until, eta, viscosity_tolerance, div_min)
    scene = sim.scene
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
        "threads": numba.config.NUMBA_NUM_THREADS,
        "viscosity_tolerance": scene.viscosity.tolerance,
        "first_step_s": t1 - t0,
        "ms_per_step": 1e3 * (t2 - t1) / len(st),
        "pressure_iterations": float(np.mean([s.pressure_iterations for s in st])),
        "divergence_iterations": float(np.mean([s.divergence_iterations for s in st])),
        "viscosity_iterations": float(np.mean([s.viscosity_iterations for s in st])),
        "density_error_avg": float(np.mean([s.density_error_avg for s in st])),
        "phase_ms": phases,
        "final": _final_rheosph(sim),
        "max_rss_bytes": rss,
    }


def _rheosph_command(spec_name: str, until: float, args, threads=None, source=None) -> tuple:
    """``(command, environment)`` of a rheosph child process on ``spec_name`` to ``until`` [s]
    (``rheosph_child``, or with more options ``rheosph_chunk_child``): ``threads`` sets
    ``NUMBA_NUM_THREADS``; ``source``, a folder holding another ``rheosph`` package, goes first
    on ``PYTHONPATH`` (``--rheosph-variant``)."""
    env = dict(os.environ)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(int(threads))
    if source is not None:
        env["PYTHONPATH"] = str(Path(source).resolve())
    cmd = [sys.executable, __file__, "--child", spec_name, "--until", repr(until), "--eta", repr(args.eta),
           "--divergence-min-iterations", str(args.divergence_min_iterations)]
    if args.viscosity_tolerance is not None:
        cmd += ["--viscosity-tolerance", repr(args.viscosity_tolerance)]
    return cmd, env


def run_rheosph(spec_name: str, until: float, args, threads=None, source=None) -> dict:
    cmd, env = _rheosph_command(spec_name, until, args, threads, source)
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if out.returncode != 0:
        raise RuntimeError(f"rheosph run {spec_name} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def rheosph_chunk_child(spec: dict, until: float, eta: float, viscosity_tolerance, div_min: int, chunk: int,
                        ctl: int, rep: int) -> None:
    """A rheosph run in chunks of ``chunk`` steps on the pipes ``ctl`` (read) and ``rep``
    (write), the protocol of ``_splash._CHUNK_DRIVER``: "ready" after the first step, then
    for each "go" the wall-clock ms per step of the next ``chunk`` steps (``Simulation.run``
    with ``max_steps``, as the full runs take them)."""
    sim = timing_simulation(spec, until, eta, viscosity_tolerance, div_min)
    sim.step()
    with os.fdopen(ctl, "r") as c, os.fdopen(rep, "w", buffering=1) as r:
        r.write("ready\n")
        while c.readline().strip() == "go":
            t0 = time.perf_counter()
            sim.run(until, max_steps=chunk)
            r.write(f"{1e3 * (time.perf_counter() - t0) / chunk!r}\n")


def start_rheosph_chunks(spec_name: str, until: float, args, chunk: int, threads=None, source=None):
    """Start ``rheosph_chunk_child`` in a process of its own: ``(process, control, report)``
    as ``_splash.start_splash_chunks`` returns them; ``threads`` and ``source`` as for
    ``_rheosph_command``."""
    cmd, env = _rheosph_command(spec_name, until, args, threads, source)
    return _splash.start_chunked(lambda ctl, rep: cmd + ["--interleave", str(chunk), "--child-fds", f"{ctl},{rep}"],
                                 env, stdout=subprocess.DEVNULL)


def splash_scene(spec: dict, eta: float, visco_max_error: float, config: dict) -> dict:
    """SPlisHSPlasH's scene (``_splash.scene_json``) of comparison scene ``spec`` in
    configuration ``config`` (its boundary method), with both density tolerances ``eta``."""
    (lo, hi), (flo, fhi) = spec["box"], spec["fluid"]
    return _splash.scene_json(lo, hi, flo, fhi, spec["spacing"], spec["dt"], 100.0 * eta, 100.0 * eta,
                              visco_max_error=visco_max_error, boundary_method=config["boundary"],
                              **spec["splash_viscosity"])


def run_splash(spec: dict, until: float, eta: float, visco_max_error: float, workdir: Path, config: dict) -> dict:
    scene = splash_scene(spec, eta, visco_max_error, config)
    r = _splash.run_splash(scene, until, workdir, threads=config["threads"], env_extra=config["env"])
    if r["n_fluid"] != _splash.lattice_count(*spec["fluid"], spec["spacing"]):
        raise RuntimeError(f"SPlisHSPlasH made {r['n_fluid']} fluid particles")
    if r["effective"]["boundaryHandlingMethod"] != config["boundary"]:
        raise RuntimeError(f"SPlisHSPlasH ran boundaryHandlingMethod {r['effective']['boundaryHandlingMethod']}")
    return {
        "n_fluid": r["n_fluid"],
        "n_boundary": r["n_boundary"],
        "n_steps": r["n_steps"],
        "threads": config["threads"],
        "omp_wait_policy": config["env"].get("OMP_WAIT_POLICY"),
        "boundary_method": config["boundary"],
        "visco_max_error": visco_max_error,
        "first_step_s": r["wall_to_first_step_end_s"],
        "ms_per_step": r["wall_ms_per_step"],
        "pressure_iterations": r["pressure_iterations"],
        "divergence_iterations": r["divergence_iterations"],
        "viscosity_iterations": r["viscosity_iterations"],
        "phase_ms": r["phase_ms"],
        "final": r["final"],
        "max_rss_bytes": r["max_rss_bytes"],
    }


# ----------------------------------------------------------------------------- table

def _median(runs, key):
    vals = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(vals) if vals else None


def summarise(runs: list) -> dict:
    n = runs[0]["n_fluid"]
    ms = _median(runs, "ms_per_step")
    rss = _median(runs, "max_rss_bytes")
    return {
        "fluid": n, "boundary": runs[0]["n_boundary"], "steps": runs[0]["n_steps"],
        "ms_per_step": ms, "all_ms_per_step": [r["ms_per_step"] for r in runs],
        "particle_steps_per_s": 1e3 * n / ms,
        "pressure_iterations": _median(runs, "pressure_iterations"),
        "divergence_iterations": _median(runs, "divergence_iterations"),
        "viscosity_iterations": _median(runs, "viscosity_iterations"),
        "peak_rss_mb": rss / 2**20, "bytes_per_particle": rss / n,
        "phase_ms": {k: statistics.median(r["phase_ms"].get(k, 0.0) for r in runs) for k in runs[0]["phase_ms"]},
        "final": runs[-1].get("final"),
    }


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def print_table(rows: list, splash_names: list) -> None:
    head = ["scene", "fluid", "steps", "rheosph ms/step", "rheosph particle-steps/s", "rheosph 1t ms/step"]
    head += [f"S {c} ms/step" for c in splash_names]
    head += ["fastest S", "fastest particle-steps/s", "ratio", "ratio 1t"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for r in rows:
        a, a1 = r["codes"]["rheosph"], r["codes"]["rheosph-1t"]
        cells = [r["scene"], f"{a['fluid']:,}", str(a["steps"]), f"{a['ms_per_step']:.1f}",
                 f"{a['particle_steps_per_s']:.3g}", f"{a1['ms_per_step']:.1f}"]
        cells += [f"{r['codes'][c]['ms_per_step']:.1f}" for c in splash_names]
        best = r["codes"][r["fastest"]]
        cells += [r["fastest"], f"{best['particle_steps_per_s']:.3g}", f"{r['ratio']:.2f}", f"{r['ratio_1t']:.2f}"]
        print("| " + " | ".join(cells) + " |")
    print()
    print("Iterations per step (pressure / divergence / viscosity) and peak RSS:")
    for r in rows:
        for code, c in r["codes"].items():
            print(f"  {r['scene']:<15} {code:<20} {_f(c['pressure_iterations'], '.2f')} / "
                  f"{_f(c['divergence_iterations'], '.2f')} / {_f(c['viscosity_iterations'], '.2f')}, "
                  f"{c['peak_rss_mb']:.0f} MB")
    print()
    print("Per-phase medians [ms per step] (rheosph: its StepStats timings; SPlisHSPlasH: its log's timers):")
    for r in rows:
        for code in ("rheosph", "rheosph-1t", r["fastest"]):
            phases = ", ".join(f"{k} {v:.1f}" for k, v in r["codes"][code]["phase_ms"].items())
            print(f"  {r['scene']:<15} {code:<20} {phases}")


SWEEP_KEYS = ["kinetic_energy_J", "max_height_m", "mean_height_m", "rms_radius_m", "max_x_m"]


def print_sweep(title: str, tolerance_name: str, res: dict) -> None:
    """The table of a tolerance sweep ``res`` (tolerance -> run): CG iterations, ms/step, the
    viscosity phase where the run has it, the fluid at the end and its largest relative
    change against the next tighter tolerance."""
    tols = sorted(res, reverse=True)
    print(f"\n{title}:")
    print(f"| {tolerance_name} | CG its/step | ms/step | viscosity ms/step | " + " | ".join(SWEEP_KEYS)
          + " | largest change vs next tighter |")
    print("|" + "---|" * (len(SWEEP_KEYS) + 5))
    for i, tol in enumerate(tols):
        f = res[tol]["final"]
        change = "-"
        if i + 1 < len(tols):
            g = res[tols[i + 1]]["final"]
            change = f"{100 * max(abs(f[k] - g[k]) / abs(g[k]) for k in SWEEP_KEYS):.2f} %"
        phase = res[tol]["phase_ms"]
        visc = phase.get("viscosity", phase.get("non_pressure_forces", float("nan")))
        print(f"| {tol:g} | {_f(res[tol]['viscosity_iterations'], '.2f')} | {res[tol]['ms_per_step']:.1f} | "
              f"{visc:.1f} | " + " | ".join(f"{f[k]:.5g}" for k in SWEEP_KEYS) + f" | {change} |")


def visco_sweep(args, names: list, tmp: Path) -> int:
    """SPlisHSPlasH alone at each viscoMaxError: the fluid at the end, change against the next
    tighter one (the viscosity column is its non-pressure forces)."""
    config = splash_configs(args.threads)[args.sweep_config]
    out = {}
    for name in names:
        spec, until = SCENES[name], scene_until(name, args)
        wd = tmp / f"{spec['geometry']}-{args.sweep_config.split('-')[0]}"
        res = {}
        for tol in args.visco_sweep:
            res[tol] = run_splash(spec, until, args.eta, tol, wd, config)
            print(f"{name} viscoMaxError {tol:g}: {res[tol]['ms_per_step']:.1f} ms/step, "
                  f"{res[tol]['viscosity_iterations']} CG its/step, {res[tol]['final']}", file=sys.stderr, flush=True)
        out[name] = res
        print_sweep(f"{name} ({args.sweep_config}, {res[args.visco_sweep[0]]['n_steps']} steps, t = {until:g} s)",
                    "viscoMaxError", res)
    if args.json:
        args.json.write_text(json.dumps({"argv": sys.argv, "visco_sweep": out}, indent=1))
    return 0


def rheosph_visco_sweep(args, names: list) -> int:
    """rheosph alone (1 thread) at each viscosity.tolerance: the fluid at the end, change
    against the next tighter one (the same measures as ``visco_sweep``)."""
    out = {}
    for name in names:
        until = scene_until(name, args)
        res = {}
        for tol in args.rheosph_visco_sweep:
            args.viscosity_tolerance = tol
            res[tol] = run_rheosph(name, until, args, threads=1)
            print(f"{name} viscosity.tolerance {tol:g}: {res[tol]['ms_per_step']:.1f} ms/step, "
                  f"{res[tol]['viscosity_iterations']:.2f} CG its/step, {res[tol]['final']}", file=sys.stderr,
                  flush=True)
        out[name] = res
        print_sweep(f"{name} (rheosph, 1 thread, {res[args.rheosph_visco_sweep[0]]['n_steps']} steps, "
                    f"t = {until:g} s)", "viscosity.tolerance", res)
    if args.json:
        args.json.write_text(json.dumps({"argv": sys.argv, "rheosph_visco_sweep": out}, indent=1))
    return 0


def interleaved(args, names: list, configs: dict) -> int:
    """Each code in a process of its own, all started first and each paused after every
    ``--interleave`` steps; a round lets each run one chunk in turn (reversed every other
    round), so that the codes are timed seconds apart, not minutes: the medians over the
    chunks, and the median of the rounds' ratios against the fastest configuration."""
    out = {}
    variants = dict(v.split("=", 1) for v in args.rheosph_variant or [])
    for name in names:
        spec, until = SCENES[name], scene_until(name, args)
        chunk = per_scene(args.interleave, name)
        if not chunk:
            raise SystemExit(f"--interleave gives no chunk length for {name}")
        rounds = max(1, (round(until / spec["dt"]) - 1) // chunk)
        stop_at = (1 + rounds * chunk + 2) * spec["dt"]  # SPlisHSPlasH must not stop before the last chunk
        if not args.no_warmup:
            for source in [None, *variants.values()]:
                run_rheosph(name, min(until, 20 * spec["dt"]), args, source=source)
        procs = {"rheosph": start_rheosph_chunks(name, stop_at, args, chunk),
                 "rheosph-1t": start_rheosph_chunks(name, stop_at, args, chunk, threads=1)}
        for vname, source in variants.items():
            procs[vname] = start_rheosph_chunks(name, stop_at, args, chunk, source=source)
        for code, cfg in configs.items():
            scene = splash_scene(spec, args.eta, args.visco_max_error, cfg)
            wd = args.workdir / f"{spec['geometry']}-{code.split('-')[0]}"
            if not (wd / "Cache").exists():  # the boundary's volume map or samples, built once, not in parallel
                run_splash(spec, 2 * spec["dt"], args.eta, args.visco_max_error, wd, cfg)
            procs[code] = _splash.start_splash_chunks(scene, stop_at, wd, chunk, code, threads=cfg["threads"],
                                                       env_extra=cfg["env"])
        times = {code: [] for code in procs}
        try:
            for code, (proc, _, rep) in procs.items():
                if rep.readline().strip() != "ready":
                    raise RuntimeError(f"{code} did not start (exit {proc.wait()})")
            order = list(procs)
            for k in range(rounds):
                for code in (order if k % 2 == 0 else order[::-1]):
                    _, ctl, rep = procs[code]
                    ctl.write("go\n")
                    line = rep.readline().strip()
                    if not line:
                        raise RuntimeError(f"{code} stopped in chunk {k + 1}")
                    times[code].append(float(line))
                print(f"{name} chunk {k + 1}/{rounds} [ms/step]: "
                      + ", ".join(f"{c} {times[c][-1]:.1f}" for c in order), file=sys.stderr, flush=True)
        finally:
            for proc, ctl, rep in procs.values():
                try:
                    ctl.write("end\n")
                    ctl.close()
                except OSError:
                    pass
                proc.wait()
                rep.close()
        splash_names = [c for c in procs if c in configs]
        med = {c: statistics.median(t) for c, t in times.items()}
        fastest = min(splash_names, key=med.get)
        per_round = [a / b for a, b in zip(times[fastest], times["rheosph"])]
        per_round_1t = [a / b for a, b in zip(times[fastest], times["rheosph-1t"])]
        out[name] = {"chunk_steps": chunk, "rounds": rounds, "ms_per_step": times, "median_ms_per_step": med,
                     "fastest": fastest, "ratio": med[fastest] / med["rheosph"],
                     "ratio_1t": med[fastest] / med["rheosph-1t"],
                     "median_round_ratio": statistics.median(per_round),
                     "median_round_ratio_1t": statistics.median(per_round_1t)}
        n = _splash.lattice_count(*spec["fluid"], spec["spacing"])
        print(f"\n{name}: {n:,} fluid particles, {rounds} chunks of {chunk} steps (steps 2-{1 + rounds * chunk}), "
              "medians over the chunks [ms/step]:")
        print("| " + " | ".join(order) + " | fastest | ratio | ratio 1t | median of the chunks' ratios | "
              "their range |")
        print("|" + "---|" * (len(order) + 5))
        print("| " + " | ".join(f"{med[c]:.1f}" for c in order)
              + f" | {fastest} | **{out[name]['ratio']:.2f}** | {out[name]['ratio_1t']:.2f} | "
              f"{out[name]['median_round_ratio']:.2f} | {min(per_round):.2f}-{max(per_round):.2f} |")
        for vname in variants:
            vr = [a / b for a, b in zip(times[fastest], times[vname])]
            out[name][f"ratio_{vname}"] = med[fastest] / med[vname]
            out[name][f"median_round_ratio_{vname}"] = statistics.median(vr)
            out[name][f"median_{vname}_over_rheosph"] = statistics.median(
                a / b for a, b in zip(times[vname], times["rheosph"]))
            print(f"{vname}: ratio {out[name][f'ratio_{vname}']:.2f}, median of the chunks' ratios "
                  f"{statistics.median(vr):.2f} ({min(vr):.2f}-{max(vr):.2f}); its time over rheosph's, median of "
                  f"the chunks {out[name][f'median_{vname}_over_rheosph']:.3f}")
    if args.json:
        args.json.write_text(json.dumps({"argv": sys.argv, "interleaved": out}, indent=1))
    return 0


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=DEFAULT_SCENES, choices=list(SCENES))
    ap.add_argument("--repeats", type=int, default=2, help="rounds of every configuration per scene")
    ap.add_argument("--until", type=float, help="simulated seconds per run (default: 0.75 column, 0.3 dam)")
    ap.add_argument("--steps", nargs="+", metavar="[SCENE=]N",
                    help="steps per run instead (until = N * dt), for every scene or per scene")
    ap.add_argument("--no-warmup", action="store_true",
                    help="skip rheosph's untimed warm-up run per scene (fills Numba's cache on a fresh install)")
    ap.add_argument("--eta", type=float, default=1e-3, help="density tolerance of both codes (relative)")
    ap.add_argument("--viscosity-tolerance", type=float, default=None,
                    help="rheosph's implicit viscosity tolerance (default: rheosph's own, viscosity.tolerance)")
    ap.add_argument("--visco-max-error", type=float, default=VISCO_MAX_ERROR,
                    help="SPlisHSPlasH's Weiler 2018 viscoMaxError (relative CG residual)")
    ap.add_argument("--divergence-min-iterations", type=int, default=1,
                    help="rheosph's least divergence iterations (SPlisHSPlasH: 1; rheosph's default: 2)")
    ap.add_argument("--threads", type=int, nargs="+", default=sorted({1, os.cpu_count() or 1}),
                    help="SPlisHSPlasH thread counts to run (default: 1 and every core)")
    ap.add_argument("--splash-configs", nargs="+", help="only these SPlisHSPlasH configurations (default: all)")
    ap.add_argument("--visco-sweep", type=float, nargs="+", help="only SPlisHSPlasH, at each viscoMaxError")
    ap.add_argument("--rheosph-visco-sweep", type=float, nargs="+",
                    help="only rheosph (1 thread), at each viscosity.tolerance")
    ap.add_argument("--sweep-config", default="maps-1t", help="SPlisHSPlasH configuration of --visco-sweep")
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "rheosph_vs_splash",
                    help="SPlisHSPlasH's scenes and boundary caches (volume maps are built once per scene)")
    ap.add_argument("--json", type=Path, help="write every run to this file")
    ap.add_argument("--interleave", nargs="+", metavar="[SCENE=]K",
                    help="run every code in a process of its own, paused every K steps, and time them chunk "
                         "by chunk in turn, for every scene or per scene (the steps of --steps or --until; "
                         "see interleaved())")
    ap.add_argument("--rheosph-variant", nargs="+", metavar="NAME=SRC",
                    help="with --interleave: also time the rheosph package in folder SRC (e.g. a git worktree's "
                         "src) on every core, as code NAME")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--child-fds", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child and args.child_fds:
        ctl, rep = (int(f) for f in args.child_fds.split(","))
        rheosph_chunk_child(SCENES[args.child], args.until, args.eta, args.viscosity_tolerance,
                            args.divergence_min_iterations, per_scene(args.interleave, args.child), ctl, rep)
        return 0
    if args.child:
        print(json.dumps(rheosph_child(SCENES[args.child], args.until, args.eta, args.viscosity_tolerance,
                                       args.divergence_min_iterations)))
        return 0
    if args.rheosph_visco_sweep:
        return rheosph_visco_sweep(args, args.scenes)
    try:
        _splash.splash_env(_splash.splash_python())
    except RuntimeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.workdir.mkdir(parents=True, exist_ok=True)
    if args.visco_sweep:
        return visco_sweep(args, args.scenes, args.workdir)
    configs = splash_configs(args.threads)
    if args.splash_configs:
        configs = {k: configs[k] for k in args.splash_configs}
    if args.interleave:
        return interleaved(args, args.scenes, configs)
    splash_names = list(configs)
    # a round: rheosph, then SPlisHSPlasH's configurations with rheosph-1t in the middle
    order = ["rheosph"] + splash_names[: len(splash_names) // 2] + ["rheosph-1t"] + splash_names[len(splash_names) // 2:]
    load = {"before": _uptime()}
    rows, raw = [], {}
    for name in args.scenes:
        spec, until = SCENES[name], scene_until(name, args)
        runs = {c: [] for c in order}
        if not args.no_warmup:  # Numba compiles what a cold cache lacks here, not in a timed run
            run_rheosph(name, min(until, 20 * spec["dt"]), args)
        for rep in range(args.repeats):
            line = []
            for code in (order if rep % 2 == 0 else order[::-1]):
                if code.startswith("rheosph"):
                    r = run_rheosph(name, until, args, threads=1 if code == "rheosph-1t" else None)
                else:
                    wd = args.workdir / f"{spec['geometry']}-{code.split('-')[0]}"
                    r = run_splash(spec, until, args.eta, args.visco_max_error, wd, configs[code])
                runs[code].append(r)
                line.append(f"{code} {r['ms_per_step']:.1f}")
            print(f"{name} round {rep + 1} [ms/step]: " + ", ".join(line), file=sys.stderr, flush=True)
        codes = {c: summarise(runs[c]) for c in order}
        fastest = min(splash_names, key=lambda c: codes[c]["ms_per_step"])
        rows.append({"scene": name, "until_s": until, "codes": codes, "fastest": fastest,
                     "ratio": codes["rheosph"]["particle_steps_per_s"] / codes[fastest]["particle_steps_per_s"],
                     "ratio_1t": codes["rheosph-1t"]["particle_steps_per_s"] / codes[fastest]["particle_steps_per_s"]})
        raw[name] = runs
    load["after"] = _uptime()
    print_table(rows, splash_names)
    print(f"\nuptime before: {load['before']}\nuptime after:  {load['after']}")
    if args.json:
        args.json.write_text(json.dumps({"argv": sys.argv, "load": load, "visco_max_error": args.visco_max_error,
                                         "rows": rows, "runs": raw}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
