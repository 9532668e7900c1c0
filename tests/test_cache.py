"""Numba's disk cache and the package's sources (``rheosph._numba.drop_stale_caches``).

Numba keys a cached kernel on the file that defines it only. A kernel that inlines a device
function of another module kept its old machine code after that module was edited; the
package therefore drops every cache file of a folder whose sources' digest changed.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from rheosph._numba import STAMP, drop_stale_caches, source_digest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "rheosph"

#: run in a fresh process on a copy of the package: D v of a small random cloud with
#: ``sph.wall_pressure.divergence_all``, which inlines ``sph.operators.pair_offset`` (with a
#: period array: its minimum-image part, ``_minimum_image``)
PROBE = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import rheosph
assert rheosph.__file__.startswith(sys.argv[1]), rheosph.__file__
from rheosph.sph.wall_pressure import divergence_all
rng = np.random.default_rng(0)
n = 12
x, v = rng.random((n, 3)), rng.random((n, 3))
start = np.arange(0, n * (n - 1) + 1, n - 1, dtype=np.int64)
idx = np.array([j for i in range(n) for j in range(n) if j != i], dtype=np.int32)
f = np.ones(idx.shape[0], dtype=np.float32)
none64, none32, nonef = np.zeros(n + 1, dtype=np.int64), np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.float32)
out = np.zeros(n)
divergence_all(x, v, np.zeros((0, 3)), start, idx, f, np.zeros((3, 0), dtype=np.float32), none64, none32, nonef,
               np.zeros(1, dtype=np.int64), none32, nonef, 1.0, np.zeros(0), np.zeros(3), out, np.zeros(0))
print(json.dumps({"value": float(out[0]), "hits": sum(divergence_all.stats.cache_hits.values())}))
"""


def _tree(root):
    (root / "sub").mkdir(parents=True)
    (root / "a.py").write_text("A = 1\n")
    (root / "sub" / "b.py").write_text("B = 1\n")
    cache = root / "sub" / "__pycache__"
    cache.mkdir()
    return cache


def _fill(cache):
    for name in ("k-1.py311.nbi", "k-1.py311.1.nbc", "b.cpython-311.pyc"):
        (cache / name).write_bytes(b"x")


def test_cache_files_are_dropped_once_per_change_of_any_source(tmp_path):
    cache = _tree(tmp_path)
    _fill(cache)
    # caches without a digest beside them (an earlier version's) go, the bytecode stays
    assert drop_stale_caches(tmp_path, [cache]) == 2
    assert sorted(p.name for p in cache.iterdir()) == sorted(["b.cpython-311.pyc", STAMP])
    assert (cache / STAMP).read_text().strip() == source_digest(tmp_path)
    # caches written since, of the same sources, stay
    _fill(cache)
    assert drop_stale_caches(tmp_path, [cache]) == 0
    assert len(list(cache.glob("*.nb?"))) == 2
    # an edit of another folder's file drops them
    (tmp_path / "a.py").write_text("A = 2\n")
    assert drop_stale_caches(tmp_path, [cache]) == 2
    assert not list(cache.glob("*.nb?"))
    assert drop_stale_caches(tmp_path, [cache]) == 0


def test_a_missing_cache_folder_is_made_with_the_digest(tmp_path):
    _tree(tmp_path)
    folder = tmp_path / "elsewhere" / "sub_cache"
    assert drop_stale_caches(tmp_path, [folder]) == 0
    assert (folder / STAMP).read_text().strip() == source_digest(tmp_path)


def test_an_edited_device_function_reaches_the_kernels_that_inline_it(tmp_path):
    """The measured failure, end to end: edit ``pair_offset``'s minimum image in a copy of the
    package and run a kernel of another module that inlines it, each time in a fresh process."""
    root = tmp_path / "pkg"
    shutil.copytree(PACKAGE, root / "rheosph", ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if k not in ("RHEOSPH_KEEP_CACHE", "NUMBA_CACHE_DIR")}

    def probe():
        out = subprocess.run([sys.executable, "-c", PROBE, str(root)], capture_output=True, text=True, env=env,
                             check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, again = probe(), probe()
    assert (first["hits"], again["hits"]) == (0, 1)  # compiled, then loaded from the cache
    assert again["value"] == first["value"]
    ops = root / "rheosph" / "sph" / "operators.py"
    text = ops.read_text()
    at = text.index("def _minimum_image(")
    old = "    return dx, dy, dz\n"
    assert old in text[at:]
    ops.write_text(text[:at] + text[at:].replace(old, "    return 2.0 * dx, dy, dz\n", 1))
    edited, edited_again = probe(), probe()
    assert edited["hits"] == 0 and edited_again["hits"] == 1
    assert edited["value"] != first["value"]
    assert edited_again["value"] == edited["value"]
