"""Run SPlisHSPlasH (the C++ SPH code, PyPI wheel ``pysplishsplash``) headless, for
side-by-side speed comparisons with rheosph.

SPlisHSPlasH lives in its own virtual environment (it pins its own numpy and bundles
OpenGL libraries); nothing here imports it. Install it once with::

    python3 -m venv /tmp/splash-venv && /tmp/splash-venv/bin/pip install pysplishsplash

``SPLASH_PYTHON`` overrides the interpreter (default ``/tmp/splash-venv/bin/python``).
Importing ``pysplishsplash`` segfaults on this machine's system GL libraries unless the two
copies bundled in ``site-packages/pysplishsplash.libs`` (``libGLdispatch-*.so*`` and
``libGLX-*.so*``) are preloaded; :func:`splash_env` sets ``LD_PRELOAD`` accordingly.

Checked against pySPlisHSPlasH 2.19.0 (single precision: every ``Real`` is float32).

Scene settings (:func:`scene_json`) and why
-------------------------------------------
All values below were read back from a running simulation (``getEnumValues`` /
``getValue*`` of the Python bindings), not only taken from documentation.

``Configuration`` (read flat, except the ``"DFSPH"`` sub-block):

* ``particleRadius`` = spacing / 2 [m]. The support radius is fixed at 4 * radius
  (= 2 * spacing), as in rheosph's cubic-spline setup.
* ``timeStepSize`` [s] with ``cflMethod`` = 0: a FIXED time step. cflMethod enum:
  0 None, 1 CFL, 2 CFL - iterations. (``cflMin/MaxTimeStepSize`` are unused with 0.)
* ``simulationMethod`` = 4 = DFSPH. Enum: 0 WCSPH, 1 PCISPH, 2 PBF, 3 IISPH, 4 DFSPH,
  5 Projective Fluids, 6 ICSPH.
* ``"DFSPH": {minIterations, maxIterations, maxError, maxIterationsV, maxErrorV,
  enableDivergenceSolver}``. Both errors are in PERCENT: ``maxError`` bounds the average
  density error (in % of rho0) of the pressure solve, ``maxErrorV`` bounds the average
  density change rate of the divergence solve (in % of rho0 per time step, i.e.
  ``eta = maxErrorV/100 * rho0 / dt``). Default ``minIterations`` is 2. Written in the
  ``"DFSPH"`` block, as SPlisHSPlasH's own scenes do (read back: they take effect).
* ``boundaryHandlingMethod``: 0 = Akinci et al. 2012 (boundary particles, the default
  here) or 2 = Bender et al. 2019 (volume maps; SPlisHSPlasH's own default). Enum:
  0 Akinci et al. 2012, 1 Koschier and Bender 2017, 2 Bender et al. 2019,
  3 Nogina and Sellan 2026. With 2 the wall box gets ``mapResolution`` (default here: one
  map cell per support radius along each axis, as SPlisHSPlasH's own box scenes use;
  SPlisHSPlasH's default is [20, 20, 20] whatever the size) and ``mapThickness`` 0.
* ``kernel`` / ``gradKernel``: 0 Cubic spline, 1 Wendland quintic C2, 2 Poly6, 3 Spiky,
  4 Precomputed cubic spline (SPlisHSPlasH's default: the same cubic spline, tabulated).
  We keep 4 by default (fastest, same kernel to table accuracy); pass ``kernel=0`` for the
  exact evaluation (some AVX code paths, e.g. Weiler 2018's boundary term, evaluate
  the cubic spline directly whatever is chosen).
* ``gravitation`` = [0, 0, -9.81] m/s^2 (z up; SPlisHSPlasH's own scenes use y up).
* Output off: ``enablePartioExport``, ``enableVTKExport``, ``enableRigidBodyExport``,
  ``enableRigidBodyVTKExport``, ``enableRigidBodyOBJExport``,
  ``enableRigidBodyPLYExport``, ``enableStateExport``, ``enableAsyncExport`` all false.
  Only the log file ``<output-dir>/log/SPH_log.txt`` is written, plus a boundary-sample
  cache ``Cache/`` next to the scene file (created before the first step, not timed).

``Materials`` (one entry, ``id`` "Fluid"): ``density0`` [kg/m^3], ``viscosityMethod`` and
the viscosity parameters. The viscosity parameters are read ONLY from a sub-block named
after the method's label (e.g. ``"Weiler et al. 2018": {...}``); flat keys are silently
ignored (verified). viscosityMethod enum: 0 None, 1 Standard viscosity,
2 Bender and Koschier 2017, 3 Peer et al. 2015, 4 Peer et al. 2016,
5 Takahashi et al. 2015 (improved), 6 Weiler et al. 2018 (implicit, CG solve).
Weiler 2018 parameters: ``viscosity`` (KINEMATIC viscosity [m^2/s]; the code uses
mu = viscosity * rho0), ``viscosityBoundary`` (same unit; 0 = no wall friction, the
default), ``viscoMaxIter`` (default 100), ``viscoMaxError`` (relative CG residual,
default 0.01). Weiler 2018 uses that single scalar for all particles: there is no
per-particle viscosity.

Non-Newtonian fluids: NOT supported by this SPlisHSPlasH build. The 2.19.0 binary has
no non-Newtonian module (no ``nonNewtonianMethod`` parameter, no Carreau / Cross /
Casson / power-law / Bingham / Herschel-Bulkley strings in the library, and no such
model among the upstream repository's viscosity sources). Unknown JSON keys are silently ignored, so
:func:`scene_json` raises instead of producing a mislabelled Newtonian run.

``RigidBodies``: one static wall box, a unit-cube mesh (written by :func:`run_splash`
next to the scene, outward-facing triangles) scaled and translated onto the container,
``isDynamic`` false, ``isWall`` true, ``mapInvert`` true (SPlisHSPlasH's "fluid is
inside" flag; it only matters to the map-based boundary methods 1 and 2),
``samplingMode`` 1 (regular triangle surface sampling, deterministic). Akinci 2012
places ONE layer of boundary particles ON the mesh surface. rheosph puts its first
wall layer half a spacing outside the inner faces, so by default the mesh is the inner
box grown by ``wall_offset`` = spacing / 2: the first fluid layer then sits one spacing
from the wall particles, as in rheosph (and as in SPlisHSPlasH's own scenes, 2r).
For volume maps (method 2) the default ``wall_offset`` is one spacing (the first fluid
layer 1.5 spacings from the map's surface), chosen by measurement: the viscous dam break
at 27k particles (nu = 2 m^2/s, dt = 1.33 ms, 2 threads) had after 6 steps a kinetic
energy of 171, 8.3, 0.17 and 0.20 J at offsets 0, 0.5, 1 and 1.5 spacings (Akinci
particles: 122, 1.28, 0.07, 0.20 J), where the free fall of the whole block gives 0.20 J:
a map surface closer to the fluid starts the run with a pressure burst.

``FluidBlocks``: SPlisHSPlasH's ``denseMode`` 0 (regular cubic lattice) puts
``round((end - start) / spacing) - 1`` particles per axis, the first at
``start + spacing``. For a block whose particle volumes fill ``[fluid_min, fluid_max]``
(centres at ``fluid_min + spacing/2, ...``) we therefore pass
``start = fluid_min - spacing/2`` and ``end = fluid_max + spacing/2``
(no ``translation`` / ``scale``). Checked: 21 x 21 x 31 = 13,671 for the paper's column,
k^3 for the dam-break block [0, 0.4]^3 with spacing 0.4 / k (k = 19, 30, 48).

What a run reports (:func:`run_splash`)
---------------------------------------
The driver (run in the SPlisHSPlasH interpreter) calls ``SimulatorBase.init`` (argv
``--no-gui --stopAt T --output-dir D scene.json``) and ``initSimulation`` (fluid
particles), then times ``runSimulation`` (wall box sampling or cache load, boundary
volumes, then the step loop) and, through ``setTimeStepCB``, the wall-clock instant of
every step's end. At exit SPlisHSPlasH logs, e.g.::

    Number of fluid particles: 6859
    Number of boundary particles: 14894
    Average time: SimStep: 40.4562 ms
    Average time: pressureSolve: 18.5741 ms
    Time sum: neighborhood_search: 94.7275 ms
    Average number: DFSPH - iterations: 20.1
    Average number: Visco iterations: 0
    Average number: DFSPH - iterationsV: 6.9

"Average time" is per call, "Time sum" the total [ms]; the per-step phase times below
are "Time sum" / number of steps. Phases: ``SimStep`` (the whole step),
``neighborhood_search``, ``precomputeValues`` (DFSPH's AVX neighbour precomputation),
``computeDFSPHFactor``, ``pressureSolve``, ``divergenceSolve``,
``computeNonPressureForces`` (viscosity and other non-pressure forces), ``CG solve``
(the Weiler 2018 viscosity solve, inside computeNonPressureForces). "Average number"
gives the mean per-step iteration counts of the pressure solve (``DFSPH - iterations``),
the divergence solve (``DFSPH - iterationsV``) and the viscosity solve
(``Visco iterations``).

A step stops the run once the simulated time exceeds ``stop_at`` (float32 time
accumulation), so ``stop_at = N * dt`` gives N or N + 1 steps: use ``n_steps``.
"""

from __future__ import annotations

import glob
import json
import os
import re
import subprocess
from pathlib import Path

DEFAULT_SPLASH_PYTHON = "/tmp/splash-venv/bin/python"
INSTALL_COMMAND = "python3 -m venv /tmp/splash-venv && /tmp/splash-venv/bin/pip install pysplishsplash"

# Enum values of pySPlisHSPlasH 2.19.0 (read back from the bindings).
SIMULATION_DFSPH = 4
CFL_NONE = 0
BOUNDARY_AKINCI2012 = 0
BOUNDARY_BENDER2019 = 2
KERNEL_CUBIC = 0
KERNEL_PRECOMPUTED_CUBIC = 4
VISCOSITY_NONE = 0
VISCOSITY_STANDARD = 1
VISCOSITY_WEILER2018 = 6
#: viscosityMethod -> the Material sub-block its parameters must be written in.
VISCOSITY_BLOCKS = {
    1: "Standard viscosity",
    2: "Bender and Koschier 2017",
    3: "Peer et al. 2015",
    4: "Peer et al. 2016",
    5: "Takahashi et al. 2015 (improved)",
    6: "Weiler et al. 2018",
}

SCENE_FILE = "scene.json"
BOX_MESH_FILE = "unit_box.obj"
RESULT_FILE = "driver_result.json"

#: log timer name -> our key (per-step means in ms end up as "<key>_ms").
PHASES = {
    "SimStep": "step",
    "neighborhood_search": "neighborhood_search",
    "precomputeValues": "precompute_values",
    "computeDFSPHFactor": "dfsph_factor",
    "pressureSolve": "pressure_solve",
    "divergenceSolve": "divergence_solve",
    "computeNonPressureForces": "non_pressure_forces",
    "CG solve": "viscosity_solve",
}
#: log counter name -> our key (mean per step).
COUNTERS = {
    "DFSPH - iterations": "pressure_iterations",
    "DFSPH - iterationsV": "divergence_iterations",
    "Visco iterations": "viscosity_iterations",
}

# A unit cube centred at the origin, triangles wound counter-clockwise seen from outside.
_BOX_VERTICES = [(x, y, z) for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)]
_BOX_QUADS = [  # 1-based vertex indices, outward normal order
    (1, 2, 4, 3),  # x = -0.5
    (5, 7, 8, 6),  # x = +0.5
    (1, 5, 6, 2),  # y = -0.5
    (3, 4, 8, 7),  # y = +0.5
    (1, 3, 7, 5),  # z = -0.5
    (2, 6, 8, 4),  # z = +0.5
]

# Runs inside the SPlisHSPlasH interpreter: argv = scene, stop_at, output dir, result file.
_DRIVER = r'''
import json, resource, sys, time
import pysplishsplash as sph

scene, stop_at, out_dir, result_path, cache = sys.argv[1:6]
base = sph.Exec.SimulatorBase()
argv = ["splash", "--no-gui", "--stopAt", stop_at, "--output-dir", out_dir, scene]
base.init(argv + ([] if cache == "cache" else ["--no-cache"]), "rheosph benchmark")
t0 = time.perf_counter()
base.initSimulation()
t1 = time.perf_counter()
ends = []
base.setTimeStepCB(lambda: ends.append(time.perf_counter()))
t2 = time.perf_counter()
base.runSimulation()
t3 = time.perf_counter()

sim = sph.Simulation.getCurrent()
S = sph.Simulation
fm = sim.getFluidModel(0)
ts = sim.getTimeStep()
dfsph = {ts.getName(i): None for i in range(ts.numParameters())}
for i in range(ts.numParameters()):
    name, typ = ts.getName(i), str(ts.getType(i))
    dfsph[name] = (ts.getValueFloat(i) if "FLOAT" in typ else
                   ts.getValueBool(i) if "BOOL" in typ else ts.getValueUInt(i))
visc = {}
vb = fm.getViscosityBase()
if vb is not None:
    for i in range(vb.numParameters()):
        name, typ = vb.getName(i), str(vb.getType(i))
        visc[name] = vb.getValueFloat(i) if "FLOAT" in typ else vb.getValueUInt(i)
effective = {
    "particle_radius_m": sim.getParticleRadius(),
    "support_radius_m": sim.getSupportRadius(),
    "dt_s": sph.TimeManager.getCurrent().getTimeStepSize(),
    "sim_time_s": sph.TimeManager.getCurrent().getTime(),
    "gravity_m_s2": [float(g) for g in sim.getVec3ValueReal(S.GRAVITATION)],
    "simulationMethod": sim.getValueInt(S.SIMULATION_METHOD),
    "cflMethod": sim.getValueInt(S.CFL_METHOD),
    "boundaryHandlingMethod": sim.getValueInt(S.BOUNDARY_HANDLING_METHOD),
    "kernel": sim.getValueInt(S.KERNEL_METHOD),
    "gradKernel": sim.getValueInt(S.GRAD_KERNEL_METHOD),
    "density0": fm.getDensity0(),
    "viscosityMethod": fm.getViscosityMethod(),
    "viscosity": visc,
    "DFSPH": dfsph,
    "n_fluid": fm.numActiveParticles(),
    # volume maps (Bender 2019) have no boundary particles
    "n_boundary": sum(getattr(sim.getBoundaryModel(i), "numberOfParticles", lambda: 0)()
                      for i in range(sim.numberOfBoundaryModels())),
}
n = fm.numActiveParticles()
xs = [fm.getPosition(i) for i in range(n)]
vs = [fm.getVelocity(i) for i in range(n)]
ms = [fm.getMass(i) for i in range(n)]
cx = sum(float(p[0]) for p in xs) / n
cy = sum(float(p[1]) for p in xs) / n
final = {
    "kinetic_energy_J": sum(0.5 * float(m) * float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) for m, v in zip(ms, vs)),
    "max_height_m": max(float(p[2]) for p in xs),
    "mean_height_m": sum(float(p[2]) for p in xs) / n,
    "rms_radius_m": (sum((float(p[0]) - cx) ** 2 + (float(p[1]) - cy) ** 2 for p in xs) / n) ** 0.5,
    "max_x_m": max(float(p[0]) for p in xs),
}
base.cleanup()
ru = resource.getrusage(resource.RUSAGE_SELF)
with open(result_path, "w") as f:
    json.dump({
        "wall_init_simulation_s": t1 - t0,
        "wall_run_s": t3 - t2,
        "wall_to_first_step_end_s": (ends[0] - t2) if ends else None,
        "wall_steps_after_first_s": (ends[-1] - ends[0]) if len(ends) > 1 else None,
        "n_steps": len(ends),
        "max_rss_bytes": ru.ru_maxrss * 1024,
        "cpu_user_s": ru.ru_utime,
        "cpu_sys_s": ru.ru_stime,
        "effective": effective,
        "final": final,
    }, f, indent=1)
'''


# Runs inside the SPlisHSPlasH interpreter for a run in chunks (:func:`start_splash_chunks`):
# argv = scene, stop_at, output dir, cache, control fd, report fd, steps per chunk. After the
# first step it writes "ready" to the report pipe and waits; on each "go" from the control
# pipe it runs that many steps and writes their wall-clock ms per step; on anything else it
# exits at once (the rest of the run, its log and clean-up skipped).
_CHUNK_DRIVER = r"""
import os, sys, time
import pysplishsplash as sph

scene, stop_at, out_dir, cache, ctl, rep, chunk = sys.argv[1:8]
ctl = os.fdopen(int(ctl), "r")
rep = os.fdopen(int(rep), "w", buffering=1)
chunk = int(chunk)
base = sph.Exec.SimulatorBase()
argv = ["splash", "--no-gui", "--stopAt", stop_at, "--output-dir", out_dir, scene]
base.init(argv + ([] if cache == "cache" else ["--no-cache"]), "rheosph benchmark")
base.initSimulation()
state = {"steps": 0, "t": 0.0}


def on_step():
    state["steps"] += 1
    n = state["steps"]
    if n > 1 and (n - 1) % chunk != 0:
        return
    now = time.perf_counter()
    rep.write("ready\n" if n == 1 else f"{1e3 * (now - state['t']) / chunk!r}\n")
    if ctl.readline().strip() != "go":
        rep.close()
        os._exit(0)
    state["t"] = time.perf_counter()


base.setTimeStepCB(on_step)
base.runSimulation()
rep.write("finished\n")
"""


def start_splash_chunks(scene: dict, stop_at: float, workdir, chunk: int, tag: str, *, threads: int | None = None,
                        env_extra: dict | None = None):
    """Start SPlisHSPlasH on ``scene`` in ``workdir`` (up to ``stop_at`` [s]) as a run in
    chunks of ``chunk`` steps (the protocol of ``_CHUNK_DRIVER``). Returns ``(process,
    control, report)``: the ``subprocess.Popen`` and the parent's ends of the two pipes
    (text files: write "go\n" to ``control``, read a line from ``report``). ``threads`` and
    ``env_extra`` as for :func:`run_splash`; the boundary cache in ``workdir`` is used (and
    made there if missing); ``tag`` names this run's files there, so that several runs can
    share a ``workdir`` and its cache."""
    python = splash_python()
    env = _run_env(python, threads, env_extra)
    work = Path(workdir).resolve()
    work.mkdir(parents=True, exist_ok=True)
    if not (work / BOX_MESH_FILE).exists():  # a run started before may be reading it now
        _write_box_mesh(work / BOX_MESH_FILE)
    scene_path = work / f"scene-{tag}.json"
    scene_path.write_text(json.dumps(scene, indent=1))
    driver = work / "_splash_chunk_driver.py"
    if not driver.exists() or driver.read_text() != _CHUNK_DRIVER:
        driver.write_text(_CHUNK_DRIVER)
    with open(work / f"stdout-{tag}.txt", "w") as so, open(work / f"stderr-{tag}.txt", "w") as se:
        return start_chunked(lambda ctl, rep: [python, str(driver), str(scene_path), repr(float(stop_at)),
                                               str(work / f"out-{tag}"), "cache", str(ctl), str(rep), str(int(chunk))],
                             env, cwd=work, stdout=so, stderr=se)


def start_chunked(command, env: dict, **popen):
    """Start a process that runs in chunks on two pipes (the protocol of ``_CHUNK_DRIVER``,
    also rheosph's in ``compare_splishsplash.rheosph_chunk_child``): ``command(ctl, rep)``
    is its argument list given the child's ends, the control pipe's read and the report
    pipe's write descriptors; ``popen`` goes to ``subprocess.Popen``. Returns ``(process,
    control, report)``: the parent's ends as text files, ``control`` line-buffered."""
    ctl_r, ctl_w = os.pipe()
    rep_r, rep_w = os.pipe()
    try:
        proc = subprocess.Popen(command(ctl_r, rep_w), env=env, pass_fds=(ctl_r, rep_w), **popen)
    finally:
        os.close(ctl_r)
        os.close(rep_w)
    return proc, os.fdopen(ctl_w, "w", buffering=1), os.fdopen(rep_r, "r")


# ----------------------------------------------------------------------------- environment

def splash_python() -> str:
    """Path of the SPlisHSPlasH venv's interpreter (``SPLASH_PYTHON`` overrides)."""
    return os.environ.get("SPLASH_PYTHON") or DEFAULT_SPLASH_PYTHON


def _missing(msg: str) -> RuntimeError:
    return RuntimeError(f"{msg}\nInstall SPlisHSPlasH into its own venv with:\n    {INSTALL_COMMAND}\n"
                        "(or point SPLASH_PYTHON at an interpreter that has pysplishsplash)")


def _libs_dir(python: str) -> Path:
    venv = Path(os.path.abspath(python)).parent.parent  # not resolve(): venv pythons are symlinks
    hits = sorted(glob.glob(str(venv / "lib" / "python3*" / "site-packages" / "pysplishsplash.libs")))
    if not hits:
        raise _missing(f"No pysplishsplash.libs folder under {venv}/lib/python3*/site-packages.")
    return Path(hits[-1])


def splash_env(python: str | None = None) -> dict:
    """``os.environ`` plus ``LD_PRELOAD`` of the GL libraries bundled with pysplishsplash."""
    python = python or splash_python()
    if not Path(python).exists():
        raise _missing(f"SPlisHSPlasH interpreter not found: {python}")
    libs = _libs_dir(python)
    pre = sorted(glob.glob(str(libs / "libGLdispatch-*.so*"))) + sorted(glob.glob(str(libs / "libGLX-*.so*")))
    if len(pre) < 2:
        raise _missing(f"libGLdispatch-*/libGLX-* not found in {libs}.")
    env = dict(os.environ)
    env["LD_PRELOAD"] = ":".join(pre + ([env["LD_PRELOAD"]] if env.get("LD_PRELOAD") else []))
    return env


def _run_env(python: str, threads: int | None, env_extra: dict | None) -> dict:
    """:func:`splash_env` with ``OMP_NUM_THREADS`` = ``threads`` (None: inherited) and the
    variables of ``env_extra`` set (a value None removes one)."""
    env = splash_env(python)
    if threads is not None:
        env["OMP_NUM_THREADS"] = str(int(threads))
    for key, value in (env_extra or {}).items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = str(value)
    return env


# ----------------------------------------------------------------------------- scene

def lattice_count(fluid_min, fluid_max, spacing: float) -> int:
    """Particles SPlisHSPlasH's denseMode-0 block makes for the block :func:`scene_json`
    writes (``start = fluid_min - s/2``, ``end = fluid_max + s/2``)."""
    n = 1
    for lo, hi in zip(fluid_min, fluid_max):
        n *= max(int(round((hi - lo + spacing) / spacing)) - 1, 0)
    return n


def scene_json(
    box_min,
    box_max,
    fluid_min,
    fluid_max,
    spacing: float,
    dt: float,
    max_error_percent: float,
    max_error_v_percent: float,
    viscosity: float = 0.0,
    viscosity_method: int = VISCOSITY_WEILER2018,
    non_newtonian: dict | None = None,
    *,
    viscosity_boundary: float = 0.0,
    visco_max_iter: int = 100,
    visco_max_error: float = 0.01,
    density0: float = 1000.0,
    gravity=(0.0, 0.0, -9.81),
    divergence_solver: bool = True,
    min_iterations: int = 2,
    max_iterations: int = 100,
    max_iterations_v: int = 100,
    kernel: int = KERNEL_PRECOMPUTED_CUBIC,
    wall_offset: float | None = None,
    boundary_method: int = BOUNDARY_AKINCI2012,
    map_resolution=None,
) -> dict:
    """SPlisHSPlasH scene: a closed static box, one fluid block, fixed ``dt``, DFSPH, no output.

    box_min, box_max : inner faces of the closed container [m].
    fluid_min, fluid_max : box filled by the fluid particles' volumes [m]; the lattice
        centres are at ``fluid_min + spacing/2 + i*spacing``.
    spacing : particle spacing (diameter) [m]; particle radius = spacing/2, support 2*spacing.
    dt : fixed time step [s] (no CFL adaptation).
    max_error_percent : DFSPH pressure solve, average density error [% of rho0].
    max_error_v_percent : DFSPH divergence solve, average density change per step [% of rho0].
    viscosity : kinematic viscosity [m^2/s] (method 6: Weiler 2018, the code multiplies by rho0).
    viscosity_method : SPlisHSPlasH viscosityMethod enum (0 none ... 6 Weiler 2018).
    non_newtonian : must be None; SPlisHSPlasH 2.19 has no non-Newtonian models.
    viscosity_boundary : fluid-wall viscosity [m^2/s] (Weiler 2018), 0 = free slip.
    visco_max_iter, visco_max_error : Weiler 2018 CG limits (relative residual).
    density0 : rest density [kg/m^3].  gravity : [m/s^2].
    divergence_solver : DFSPH's divergence-free solve on/off.
    kernel : 0 cubic spline, 4 precomputed cubic spline (also used for the gradient).
    wall_offset : the wall mesh is the inner box grown by this [m] (Akinci particles sit on
        the mesh surface); default spacing/2 for Akinci walls, where rheosph puts its first
        wall layer, and one spacing for volume maps (see the module docstring).
    boundary_method : boundaryHandlingMethod, 0 Akinci 2012 or 2 Bender 2019 (volume maps).
    map_resolution : volume-map cells per axis (method 2); default one cell per support
        radius (2 spacings) of the wall box.
    """
    if non_newtonian is not None:
        raise NotImplementedError(
            "SPlisHSPlasH 2.19.0 (pysplishsplash) has no non-Newtonian viscosity model "
            "(no nonNewtonianMethod; Weiler 2018 takes one scalar viscosity). Unknown scene "
            "keys would be ignored silently, so a non-Newtonian run is refused.")
    if viscosity_method not in (VISCOSITY_NONE, *VISCOSITY_BLOCKS):
        raise ValueError(f"unknown viscosityMethod {viscosity_method}")
    if boundary_method not in (BOUNDARY_AKINCI2012, BOUNDARY_BENDER2019):
        raise ValueError(f"boundaryHandlingMethod {boundary_method}: only 0 (Akinci) and 2 (volume maps) are set up")
    s = float(spacing)
    if wall_offset is None:
        wall_offset = 0.5 * s if boundary_method == BOUNDARY_AKINCI2012 else 1.0 * s
    off = float(wall_offset)
    lo = [float(a) - off for a in box_min]
    hi = [float(b) + off for b in box_max]
    wall = {}
    if boundary_method == BOUNDARY_BENDER2019:
        if map_resolution is None:
            map_resolution = [max(int(round((b - a) / (2.0 * s))), 1) for a, b in zip(lo, hi)]
        wall = {"mapThickness": 0.0, "mapResolution": [int(r) for r in map_resolution]}

    material = {"id": "Fluid", "density0": float(density0), "viscosityMethod": int(viscosity_method)}
    if viscosity_method != VISCOSITY_NONE:
        params = {"viscosity": float(viscosity)}
        if viscosity_method == VISCOSITY_WEILER2018:
            params.update(viscosityBoundary=float(viscosity_boundary),
                          viscoMaxIter=int(visco_max_iter), viscoMaxError=float(visco_max_error))
        material[VISCOSITY_BLOCKS[viscosity_method]] = params

    return {
        "Configuration": {
            "particleRadius": 0.5 * s,
            "timeStepSize": float(dt),
            "cflMethod": CFL_NONE,
            "simulationMethod": SIMULATION_DFSPH,
            "boundaryHandlingMethod": int(boundary_method),
            "kernel": int(kernel),
            "gradKernel": int(kernel),
            "gravitation": [float(g) for g in gravity],
            "enablePartioExport": False,
            "enableVTKExport": False,
            "enableRigidBodyExport": False,
            "enableRigidBodyVTKExport": False,
            "enableRigidBodyOBJExport": False,
            "enableRigidBodyPLYExport": False,
            "enableStateExport": False,
            "enableAsyncExport": False,
            "DFSPH": {
                "minIterations": int(min_iterations),
                "maxIterations": int(max_iterations),
                "maxError": float(max_error_percent),
                "maxIterationsV": int(max_iterations_v),
                "maxErrorV": float(max_error_v_percent),
                "enableDivergenceSolver": bool(divergence_solver),
            },
        },
        "Materials": [material],
        "RigidBodies": [{
            "geometryFile": BOX_MESH_FILE,
            "translation": [0.5 * (a + b) for a, b in zip(lo, hi)],
            "rotationAxis": [1.0, 0.0, 0.0],
            "rotationAngle": 0.0,
            "scale": [b - a for a, b in zip(lo, hi)],
            "isDynamic": False,
            "isWall": True,
            "mapInvert": True,
            "samplingMode": 1,
            **wall,
        }],
        "FluidBlocks": [{
            "id": "Fluid",
            "denseMode": 0,
            "start": [float(a) - 0.5 * s for a in fluid_min],
            "end": [float(b) + 0.5 * s for b in fluid_max],
        }],
    }


def _write_box_mesh(path: Path) -> None:
    lines = ["# unit cube centred at the origin (rheosph benchmark wall)"]
    lines += [f"v {x} {y} {z}" for x, y, z in _BOX_VERTICES]
    for a, b, c, d in _BOX_QUADS:
        lines += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    path.write_text("\n".join(lines) + "\n")


# ----------------------------------------------------------------------------- log

_NUM = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
_RE_TIME_AVG = re.compile(r"Average time: (.+?): " + _NUM + r" ms")
_RE_TIME_SUM = re.compile(r"Time sum: (.+?): " + _NUM + r" ms")
_RE_NUM_AVG = re.compile(r"Average number: (.+?): " + _NUM)
_RE_NUM_SUM = re.compile(r"Total number: (.+?): " + _NUM)
_RE_FLUID = re.compile(r"Number of fluid particles: (\d+)")
_RE_BOUNDARY = re.compile(r"Number of boundary particles: (\d+)")


def parse_log(text: str) -> dict:
    """The numbers SPlisHSPlasH logs: particle counts, timers [ms] and counters."""
    out = {"n_fluid": None, "n_boundary": None,
           "time_avg_ms": {}, "time_sum_ms": {}, "count_avg": {}, "count_sum": {}}
    fluid, boundary = [], []
    for line in text.splitlines():
        for rx, key in ((_RE_TIME_AVG, "time_avg_ms"), (_RE_TIME_SUM, "time_sum_ms"),
                        (_RE_NUM_AVG, "count_avg"), (_RE_NUM_SUM, "count_sum")):
            m = rx.search(line)
            if m:
                out[key][m.group(1).strip()] = float(m.group(2))
                break
        else:
            if (m := _RE_FLUID.search(line)):
                fluid.append(int(m.group(1)))
            elif (m := _RE_BOUNDARY.search(line)):
                boundary.append(int(m.group(1)))
    if fluid:
        out["n_fluid"] = sum(fluid)
    if boundary:
        out["n_boundary"] = sum(boundary)
    return out


# ----------------------------------------------------------------------------- run

def run_splash(scene: dict, stop_at: float, workdir, *, threads: int | None = None,
               timeout: float | None = None, use_cache: bool = True, env_extra: dict | None = None) -> dict:
    """Write ``scene`` to ``workdir`` and run SPlisHSPlasH on it up to ``stop_at`` [s].

    Runs in a subprocess with :func:`splash_python` and :func:`splash_env`;
    ``threads`` sets ``OMP_NUM_THREADS`` (None: inherited); ``env_extra`` sets variables
    (e.g. ``OMP_WAIT_POLICY``; a value None removes one); ``use_cache`` lets SPlisHSPlasH
    reuse the wall's boundary samples from ``workdir/Cache`` (not timed either way).
    Returns a dict:

    * ``n_fluid``, ``n_boundary``: particle counts from the log;
    * ``n_steps``: steps taken (time-step callbacks); ``dt_s``; ``sim_time_s``;
    * ``wall_run_s``: wall time of ``runSimulation`` (boundary set-up + all steps),
      ``wall_to_first_step_end_s`` (boundary set-up + step 1), ``wall_steps_after_first_s``
      (steps 2..n) and ``wall_ms_per_step`` = that / (n - 1): set-up and the first step
      excluded; ``wall_init_simulation_s`` (fluid set-up, not in wall_run_s);
    * ``ms_per_step`` (SPlisHSPlasH's own SimStep timer, all n steps) and ``phase_ms``:
      per-step means [ms] of the phases in :data:`PHASES` (Time sum / n_steps);
    * ``pressure_iterations``, ``divergence_iterations``, ``viscosity_iterations``: mean
      per step, from the log's counters (None if absent);
    * ``max_rss_bytes`` (the child's own peak RSS), ``cpu_user_s``, ``cpu_sys_s``;
    * ``effective``: the settings read back from the running simulation;
    * ``final``: the fluid at the end: ``kinetic_energy_J``, ``max_height_m``,
      ``mean_height_m``, ``rms_radius_m`` (horizontal, about the centroid), ``max_x_m``;
    * ``log``: everything parsed from the log; ``log_path``, ``workdir``.
    """
    python = splash_python()
    env = _run_env(python, threads, env_extra)
    work = Path(workdir).resolve()
    work.mkdir(parents=True, exist_ok=True)
    out_dir = work / "out"
    log_path = out_dir / "log" / "SPH_log.txt"
    result_path = work / RESULT_FILE
    for stale in (log_path, result_path):
        if stale.exists():
            stale.unlink()
    _write_box_mesh(work / BOX_MESH_FILE)
    scene_path = work / SCENE_FILE
    scene_path.write_text(json.dumps(scene, indent=1))
    driver = work / "_splash_driver.py"
    driver.write_text(_DRIVER)

    cmd = [python, str(driver), str(scene_path), repr(float(stop_at)), str(out_dir), str(result_path),
           "cache" if use_cache else "no-cache"]
    with open(work / "stdout.txt", "w") as so, open(work / "stderr.txt", "w") as se:
        proc = subprocess.run(cmd, cwd=work, env=env, stdout=so, stderr=se, timeout=timeout)
    if proc.returncode != 0 or not result_path.exists():
        tail = (work / "stderr.txt").read_text()[-2000:] + (work / "stdout.txt").read_text()[-2000:]
        raise RuntimeError(f"SPlisHSPlasH run failed (exit {proc.returncode}) in {work}:\n{tail}")

    res = json.loads(result_path.read_text())
    log = parse_log(log_path.read_text() if log_path.exists() else (work / "stdout.txt").read_text())
    n = res["n_steps"]
    eff = res["effective"]
    phase_ms = {key: log["time_sum_ms"][name] / n
                for name, key in PHASES.items() if n and name in log["time_sum_ms"]}
    counts = {key: log["count_avg"].get(name) for name, key in COUNTERS.items()}
    wall_after = res["wall_steps_after_first_s"]
    return {
        "n_fluid": log["n_fluid"] if log["n_fluid"] is not None else eff["n_fluid"],
        "n_boundary": log["n_boundary"] if log["n_boundary"] is not None else eff["n_boundary"],
        "n_steps": n,
        "dt_s": eff["dt_s"],
        "sim_time_s": eff["sim_time_s"],
        "threads": env.get("OMP_NUM_THREADS"),
        "wall_run_s": res["wall_run_s"],
        "wall_to_first_step_end_s": res["wall_to_first_step_end_s"],
        "wall_steps_after_first_s": wall_after,
        "wall_ms_per_step": 1e3 * wall_after / (n - 1) if wall_after is not None and n > 1 else None,
        "wall_init_simulation_s": res["wall_init_simulation_s"],
        "ms_per_step": phase_ms.get("step"),
        "phase_ms": phase_ms,
        **counts,
        "max_rss_bytes": res["max_rss_bytes"],
        "cpu_user_s": res["cpu_user_s"],
        "cpu_sys_s": res["cpu_sys_s"],
        "effective": eff,
        "final": res.get("final"),
        "log": log,
        "log_path": str(log_path),
        "workdir": str(work),
    }


def dam_break_scene(k: int, dt: float, max_error_percent: float = 0.05,
                    max_error_v_percent: float = 0.1, **kw) -> dict:
    """Dam break: tank [0,1.2]x[0,0.4]x[0,0.8] m, water [0,0.4]^3 m, spacing 0.4/k (k^3 particles)."""
    return scene_json((0.0, 0.0, 0.0), (1.2, 0.4, 0.8), (0.0, 0.0, 0.0), (0.4, 0.4, 0.4),
                      0.4 / k, dt, max_error_percent, max_error_v_percent, **kw)


if __name__ == "__main__":
    import tempfile

    k = 19
    scene = dam_break_scene(k, dt=5e-4, viscosity=0.01, viscosity_method=VISCOSITY_WEILER2018)
    with tempfile.TemporaryDirectory(prefix="splash_smoke_") as tmp:
        result = run_splash(scene, 0.05, tmp)
    result.pop("log")
    print(json.dumps(result, indent=1))
    assert result["n_fluid"] == k ** 3, result["n_fluid"]
