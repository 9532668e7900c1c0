"""Cost of a checkpoint: write time, file size, read-back time.

Usage: NUMBA_NUM_THREADS=1 python benchmarks/checkpoint_cost.py [FOLDER] [--spacing S] [--steps N]

Builds the default dam break at spacing S (0.4 / 48 m: 110,592 fluid particles), takes N
steps (so the Verlet lists and solver state exist), then writes the checkpoint 5 times
(atomic: temporary file, fsync, rename) into FOLDER and reads it back, and prints the
median times, the size, and the time of one step for comparison.
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import rheosph
from rheosph.io.checkpoint import read_checkpoint, write_checkpoint


def main():
    p = argparse.ArgumentParser()
    p.add_argument("folder", nargs="?", type=Path, default=None)
    p.add_argument("--spacing", type=float, default=0.4 / 48)
    p.add_argument("--steps", type=int, default=5)
    args = p.parse_args()
    folder = args.folder or Path(tempfile.mkdtemp())
    scene = rheosph.load_scene("default", [f"particles.spacing={args.spacing!r}"])
    sim = rheosph.Simulation(scene)
    step_times = []
    for _ in range(args.steps):
        t0 = time.perf_counter()
        sim.step()
        step_times.append(time.perf_counter() - t0)
    meta = {"scene": scene.model_dump(mode="json")}
    writes, reads = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        path = write_checkpoint(folder, sim.checkpoint_state(), meta, sim.step_count)
        writes.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        arrays, _ = read_checkpoint(path)
        reads.append(time.perf_counter() - t0)
    size = path.stat().st_size
    print(f"{sim.particles.n} fluid + {sim.boundary.n} boundary particles, folder {folder}")
    print(f"checkpoint write: {1e3 * statistics.median(writes):.0f} ms (median of 5; min "
          f"{1e3 * min(writes):.0f}, max {1e3 * max(writes):.0f}), size {size / 1e6:.1f} MB "
          f"({size / 2**20:.1f} MiB), read back {1e3 * statistics.median(reads):.0f} ms")
    print(f"one step: {1e3 * statistics.median(step_times[1:] or step_times):.0f} ms (median of the "
          f"steps after the first)")
    largest = sorted(((a.nbytes, k) for k, a in arrays.items()), reverse=True)[:5]
    print("largest members: " + ", ".join(f"{k} {b / 1e6:.1f} MB" for b, k in largest))


if __name__ == "__main__":
    main()
