"""Kill a run with SIGKILL several times, resume it each time, compare with an uninterrupted run.

Usage: NUMBA_NUM_THREADS=1 python benchmarks/kill_resume.py OUT [--scene default] [--until 2]
       [--kills 3] [--every 30] [--set KEY=VALUE ...]

Runs ``rheosph run SCENE --until T`` once uninterrupted into OUT/full, then into OUT/cut,
killing it (SIGKILL) after every ``--every`` seconds of wall time, ``--kills`` times, and
resuming with ``--resume``. Prints the wall times, then compares every frame of the two
series byte for byte and the step column of stats.csv.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path


def run(args, out, extra=(), kill_after=None):
    cmd = [sys.executable, "-m", "rheosph.cli.main", "run", args.scene, "--out", str(out), "--until",
           str(args.until), "-q", *[a for s in args.set for a in ("--set", s)], *extra]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        proc.wait(timeout=kill_after)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    _, err = proc.communicate()
    return proc.returncode, time.monotonic() - t0, err


def frames(out):
    return [d.get("file") for d in ET.parse(out / "series.pvd").getroot().iter("DataSet")]


def steps(out):
    lines = (out / "stats.csv").read_text().splitlines()
    col = lines[0].split(",").index("step")
    return [int(line.split(",")[col]) for line in lines[1:]]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out", type=Path)
    p.add_argument("--scene", default="default")
    p.add_argument("--until", type=float, default=2.0)
    p.add_argument("--kills", type=int, default=3)
    p.add_argument("--every", type=float, default=30.0)
    p.add_argument("--set", action="append", default=["output.checkpoint_interval=0.1"])
    args = p.parse_args()
    full, cut = args.out / "full", args.out / "cut"
    code, wall, err = run(args, full, ["--overwrite"])
    print(f"uninterrupted: exit {code}, {wall:.1f} s wall", flush=True)
    assert code == 0, err
    code, wall, err = run(args, cut, ["--overwrite"], kill_after=args.every)
    print(f"run 1: exit {code} after {wall:.1f} s (SIGKILL = -9)", flush=True)
    for k in range(args.kills):
        last = k == args.kills - 1
        code, wall, err = run(args, cut, ["--resume"], kill_after=None if last else args.every)
        print(f"resume {k + 1}: exit {code} after {wall:.1f} s", flush=True)
    assert code == 0, err
    fa, fb = frames(full), frames(cut)
    same = [f for f in fa if (full / f).read_bytes() == (cut / f).read_bytes()]
    print(f"frames: {len(fa)} uninterrupted, {len(fb)} killed and resumed, {len(same)} identical byte for byte")
    print(f"stats.csv steps: {len(steps(full))} / {len(steps(cut))}, each once: "
          f"{steps(cut) == list(range(len(steps(cut))))}, equal: {steps(full) == steps(cut)}")
    ok = fa == fb and len(same) == len(fa) and steps(full) == steps(cut)
    print("IDENTICAL" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    sys.exit(main())
