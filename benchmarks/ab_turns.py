"""Two versions of rheosph on one comparison scene, in alternating turns of a few steps.

    git worktree add /tmp/old <commit>
    python benchmarks/ab_turns.py column-cy /tmp/old/src src --warmup 100 --turn-steps 30 --turns 20

On a shared machine the speed of a core drifts by a factor of two within minutes, so two
runs one after the other compare the machine's hours, not the code. Here each version runs
in its own process (``PYTHONPATH`` set to the given source folder), both are warmed up
(Numba compiled or loaded), and then they take turns of ``--turn-steps`` steps, the order
reversed every turn. Each turn's ms per step is divided by the first version's in the same
pair of turns; the median of those ratios is printed with each version's median step and
phases (``StepStats.timings``). The scene and settings are those of
``compare_splishsplash.py``'s timings (fixed dt, eta 1e-3, at least one divergence
iteration). Nothing is asserted.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from statistics import median
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def _child(scene: str, warmup: int) -> int:
    """Run ``scene`` and answer each line "N" on stdin with one JSON line: the wall time per
    step [s] of the next N steps and their phases [s per step]."""
    import compare_splishsplash as C

    sim = C.timing_simulation(C.SCENES[scene])
    for _ in range(warmup):
        sim.step()
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        n, first = int(line), len(sim.stats)
        t0 = time.perf_counter()
        for _ in range(n):
            sim.step()
        wall = (time.perf_counter() - t0) / n
        phases = {}
        for st in sim.stats[first:]:
            for k, v in st.timings.items():
                phases[k] = phases.get(k, 0.0) + v / n
        print(json.dumps({"wall": wall, "phases": phases}), flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", help="a scene of compare_splishsplash.py (column-cy, dam-visc-27k, ...)")
    ap.add_argument("sources", nargs="+", help="source folders to put on PYTHONPATH, one per version "
                                               "(the first is the reference)")
    ap.add_argument("--warmup", type=int, default=100, help="untimed steps first")
    ap.add_argument("--turn-steps", type=int, default=30, help="steps per turn")
    ap.add_argument("--turns", type=int, default=20, help="turns per version")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return _child(args.scene, args.warmup)
    import compare_splishsplash as C

    if args.scene not in C.SCENES:
        ap.error(f"scene must be one of {', '.join(C.SCENES)}, got {args.scene!r}")
    if len(args.sources) < 2:
        ap.error("give at least two source folders")
    for src in args.sources:
        if not (Path(src) / "rheosph" / "__init__.py").is_file():
            ap.error(f"{src} holds no rheosph package (expected {src}/rheosph/__init__.py)")
    procs = [subprocess.Popen([sys.executable, __file__, args.scene, *args.sources, "--child", "--warmup",
                               str(args.warmup)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(Path(src).resolve())))
             for src in args.sources]
    try:
        for p in procs:
            if "ready" not in json.loads(p.stdout.readline() or "{}"):
                raise SystemExit(f"a version failed to start (exit code {p.wait()})")
        turns = [[] for _ in procs]
        for t in range(args.turns):
            order = range(len(procs)) if t % 2 == 0 else reversed(range(len(procs)))
            for k in order:
                procs[k].stdin.write(f"{args.turn_steps}\n")
                procs[k].stdin.flush()
                turns[k].append(json.loads(procs[k].stdout.readline()))
    finally:
        for p in procs:
            p.stdin.close()
            p.wait()
    base = [r["wall"] for r in turns[0]]
    for src, rs in zip(args.sources, turns):
        ratio = median([r["wall"] / b for r, b in zip(rs, base)])
        phases = " ".join(f"{k} {1e3 * median([r['phases'][k] for r in rs]):.2f}" for k in rs[0]["phases"])
        print(f"{src}: {1e3 * median([r['wall'] for r in rs]):.2f} ms/step (median of {len(rs)} turns), "
              f"ratio to the first {ratio:.3f}; phases [ms/step] {phases}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
