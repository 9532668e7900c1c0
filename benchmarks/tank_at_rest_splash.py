"""The water tank of ``tank_at_rest.py`` in SPlisHSPlasH (DFSPH), for comparison.

    python benchmarks/tank_at_rest_splash.py                       # Akinci walls, dt 5e-3 s
    python benchmarks/tank_at_rest_splash.py --dt 1e-3 --boundary 2 --nu 0.01

A tank 1 m deep and 0.4 m wide on the cubic lattice (30 layers by default), DFSPH with
maxError = maxErrorV = 0.1 % (rheosph's eta = 1e-3), a fixed step, Weiler 2018 viscosity,
held for 20 sqrt(H/g). Prints max and rms |v| and the highest particle every 100 steps and
max |v| / sqrt(gH) after 5 sqrt(H/g) (issue 12's bound: 1e-3). Needs SPlisHSPlasH in its
own venv (see ``_splash.py``). Nothing is asserted.
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _splash  # noqa: E402

G, H, W = 9.81, 1.0, 0.4

_DRIVER = r'''
import sys, numpy as np, pysplishsplash as sph
scene, out, stop, settle, g, hh = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])
base = sph.Exec.SimulatorBase()
base.init(["x", "--no-gui", "--stopAt", stop, "--output-dir", out, scene], "tank")
base.initSimulation()
n = [0]
worst = [0.0]
def cb():
    n[0] += 1
    if n[0] % 20:
        return
    fm = sph.Simulation.getCurrent().getFluidModel(0)
    k = fm.numActiveParticles()
    v = np.array([fm.getVelocity(i) for i in range(k)])
    sp = np.linalg.norm(v, axis=1)
    t = sph.TimeManager.getCurrent().getTime()
    if t >= settle:
        worst[0] = max(worst[0], float(sp.max()))
    if n[0] % 100 == 0:
        top = max(fm.getPosition(i)[2] for i in range(k))
        print(f"t = {t:6.3f} s  max |v| {sp.max():.3e}  rms |v| {np.sqrt((sp ** 2).mean()):.3e} m/s  top {top:.4f} m",
              flush=True)
base.setTimeStepCB(cb)
base.runSimulation()
print(f"max |v| / sqrt(gH) after {settle:.2f} s: {worst[0] / np.sqrt(g * hh):.3e}")
base.cleanup()
'''


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=30)
    ap.add_argument("--dt", type=float, default=5e-3, help="fixed time step [s]")
    ap.add_argument("--boundary", type=int, default=0, help="boundaryHandlingMethod: 0 Akinci 2012, 2 Bender 2019")
    ap.add_argument("--nu", type=float, default=1e-6, help="kinematic viscosity [m^2/s]")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    scene = _splash.scene_json([0, 0, 0], [W, W, H + 0.2], [0, 0, 0], [W, W, H], H / a.layers, a.dt, 0.1, 0.1,
                               viscosity=a.nu)
    scene["Configuration"]["boundaryHandlingMethod"] = a.boundary
    work = Path(tempfile.mkdtemp(prefix="rheosph-tank-splash-"))
    _splash._write_box_mesh(work / _splash.BOX_MESH_FILE)
    (work / "scene.json").write_text(json.dumps(scene))
    (work / "driver.py").write_text(_DRIVER)
    env = _splash.splash_env()
    env["OMP_NUM_THREADS"] = str(a.threads)
    cmd = [_splash.splash_python(), str(work / "driver.py"), str(work / "scene.json"), str(work / "out"),
           repr(20 * math.sqrt(H / G)), repr(5 * math.sqrt(H / G)), repr(G), repr(H)]
    proc = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True)
    for line in proc.stdout.splitlines():
        if line.startswith(("t = ", "max |v|")):
            print(line)
    if proc.returncode:
        print(proc.stderr[-2000:], file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
