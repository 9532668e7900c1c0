"""Numba compilation options, defined once for the whole package.

``FASTMATH`` is the LLVM fast-math flag set {nsz, arcp, contract, afn, reassoc}.
It deliberately leaves out ``nnan`` and ``ninf``: ``fastmath=True`` would turn
those on and let LLVM delete the ``isnan``/``isinf`` checks that the failure
detection relies on.

Kernels never read tunable module globals (Numba freezes globals at compile
time); every tunable is an argument.

Threads: Numba's OpenMP layer (the one it picks here) keeps its idle worker threads
spinning for a while after each parallel loop (libgomp's default, GOMP_SPINCOUNT 300,000,
then they sleep). A step runs a few dozen short parallel loops, so on an idle machine the
spin is what makes two threads faster than one: with OMP_WAIT_POLICY=PASSIVE (rheosph's
default before) each loop waited for a sleeping thread to wake, and two threads were slower
than one (docs/performance.md). When another process holds a core, the spinning threads
stall instead; ``rheosph.threads.ThreadTuner`` (``Simulation(threads="auto")``, the
default) then runs the steps on one thread. rheosph sets no OpenMP variable: the user's
OMP_WAIT_POLICY / GOMP_SPINCOUNT apply as they are.

The disk cache (``cache=True``). Numba keys a cached kernel on the contents of the file that
defines it, not of the files whose device functions it inlines: after an edit of
``sph/operators.py`` the kernels of ``sph/wall_pressure.py`` that inline its
``pair_offset`` loaded their old machine code from the cache and computed with the old
function (measured with Numba 0.68.1 on a copy of the package; ``tests/test_cache.py``).
So at import this module compares a digest of all the package's sources with the one
stored beside each of its cache folders, and where they differ it deletes that folder's
cache files (``drop_stale_caches``): after any change to the package every kernel compiles
anew, once. An installed copy whose files do not change keeps its cache.
``RHEOSPH_KEEP_CACHE=1`` turns the check off (Numba's own rule alone).
"""

import hashlib
import os
from pathlib import Path

FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})

#: options for serial device functions (inlined into the parallel drivers)
DEVICE = dict(cache=True, fastmath=set(FASTMATH), inline="always")
#: options for device functions whose implementation is chosen by their arguments' types
#: (``numba.extending.overload``): compiled into each calling kernel (and its cache) and left
#: to LLVM to inline. Numba's own inlining (``inline="always"``) of such a choice trips an
#: internal check of Numba 0.68.1 (NumbaIRAssumptionWarning) and was no faster (measured)
DEVICE_OVERLOAD = dict(jit_options=dict(fastmath=set(FASTMATH)))
#: device functions left to LLVM to inline or call: the neighbour search's cell scans.
#: Numba's own inlining of them into every variant of the search made the set-up of the
#: default scene compile in 23.5 s instead of 10.4 s on a fresh cache, and the search was
#: no faster (neighbour phase of the paper's column 4.5-4.6 ms a step either way, 1 thread)
CALLED = dict(cache=True, fastmath=set(FASTMATH))
#: options for serial njit routines
SERIAL = dict(cache=True, fastmath=set(FASTMATH))
#: options for parallel drivers
PARALLEL = dict(cache=True, fastmath=set(FASTMATH), parallel=True)


#: the package's directory; the file beside each of its cache folders holding the digest
#: of the sources the cached kernels were compiled from
PACKAGE = Path(__file__).resolve().parent
STAMP = "rheosph-sources.sha256"


def _sources(root: Path) -> list:
    """The Python source files under ``root``, sorted (none from ``__pycache__``)."""
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def source_digest(root: Path = PACKAGE, sources=None) -> str:
    """sha256 (hex) of the Python sources under ``root`` (``sources``: their list, if known):
    each file's path relative to it and its bytes, in sorted order."""
    h = hashlib.sha256()
    for path in _sources(root) if sources is None else sources:
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def cache_folders(root: Path = PACKAGE, sources=None) -> list:
    """The folder where Numba keeps the cache of the kernels of each source folder under
    ``root``, by Numba's own order: under ``NUMBA_CACHE_DIR`` when it is set, else the source
    folder's ``__pycache__`` when that can be written, else the user-wide cache folder. Where
    this Numba's naming of the other two cannot be found, only ``__pycache__`` folders.
    ``sources``: the list of ``_sources(root)``, if known."""
    dirs = sorted({p.parent for p in (_sources(root) if sources is None else sources)})
    try:  # Numba's naming of the other two locations (not public API: guarded)
        from numba.core import caching, config
        from numba.misc.appdirs import AppDirs

        def elsewhere(base, d):
            return Path(base) / caching._CacheLocator.get_suitable_cache_subpath(str(d / "__init__.py"))

        user_dir = config.CACHE_DIR
        user_wide = AppDirs(appname="numba", appauthor=False).user_cache_dir
    except Exception:  # noqa: BLE001
        return [d / "__pycache__" for d in dirs]
    out = []
    for d in dirs:
        if user_dir:
            out.append(elsewhere(user_dir, d))
        elif os.access(d / "__pycache__" if (d / "__pycache__").is_dir() else d, os.W_OK):
            out.append(d / "__pycache__")
        else:
            out.append(elsewhere(user_wide, d))
    return out


def drop_stale_caches(root: Path = PACKAGE, folders=None) -> int:
    """Delete the Numba cache files (``*.nbi``, ``*.nbc``) of every cache folder whose stored
    digest is not ``source_digest(root)`` (or that has none: a cache of an earlier version),
    and store the digest there; ``folders``: the folders to look at (default
    ``cache_folders(root)``; made where missing). Returns the number of files deleted. A
    folder that cannot be made, read or written is left as it is."""
    sources = _sources(root)  # one walk of the tree for the digest and the folders
    digest = source_digest(root, sources)
    dropped = 0
    for folder in cache_folders(root, sources) if folders is None else folders:
        stamp = folder / STAMP
        try:
            # made here if it is not there yet, so that the caches written into it later
            # are known to be of these sources
            folder.mkdir(parents=True, exist_ok=True)
            if stamp.is_file() and stamp.read_text().strip() == digest:
                continue
            for f in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
                f.unlink(missing_ok=True)
                dropped += 1
            tmp = folder / f"{STAMP}.{os.getpid()}"
            tmp.write_text(digest + "\n")
            os.replace(tmp, stamp)
        except OSError:
            continue
    return dropped


if os.environ.get("RHEOSPH_KEEP_CACHE", "0") != "1":
    drop_stale_caches()
