"""Compiling the Numba kernels on a fresh install, on more than one core.

Numba compiles a kernel at its first call, one at a time (its compiler holds a lock), and
``cache=True`` keeps the result on disk. On a fresh install the first run of a scene
therefore spends some 35 s on one core compiling before its first step ends
(docs/performance.md, "Start-up"). This module has other processes compile them, one per
core:

* ``signatures.json`` (next to this file) lists, for each kind of scene (a *profile*), the
  kernels its set-up and first steps compile, with their argument types, in the order the
  run first calls them. ``python -m rheosph.warmup record`` writes it anew (each profile is
  recorded in a fresh process with an empty cache);
* :func:`compile_elsewhere` (called by ``Simulation`` when the cache is cold) has one process
  per core compile the profile's list, handing each the next entry (the longest recorded
  first) as soon as it is done with the last (:func:`compile_in_processes`), and waits for
  them; the run then loads the kernels from the cache, as every later run does. A kernel
  compiled in the process that runs it gave other last bits than the same kernel loaded
  from the cache (docs/performance.md, "The cache after a change of the sources"):
  compiled in the run itself, a fresh install's first run differed from its reruns;
* ``rheosph warmup`` compiles every profile on every core, before any run.

A list that no longer matches the code costs time, not correctness: an entry whose
function is gone, or whose types the code no longer passes, is compiled for nothing or
skipped, and the run compiles what it needs itself. ``tests/test_warmup.py`` checks that
the shipped list is the one the code compiles now.

``RHEOSPH_COMPILE_WORKER=0`` turns the other processes off: the run compiles what it calls.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from numba.core import types

from .threads import usable_cores

SIGNATURES = Path(__file__).with_name("signatures.json")
#: the scene each profile is recorded on (``load_scene`` names) and the steps it takes
PROFILES = {"explicit": "default", "implicit": "paper/water-column-implicit", "implicit-periodic": "channel"}
RECORD_STEPS = 3
ENV_SWITCH = "RHEOSPH_COMPILE_WORKER"

_SCALARS = {str(t): t for t in (types.float64, types.float32, types.int64, types.int32, types.int8,
                                types.uint8, types.uint32, types.uint64, types.boolean, types.none)}


class UnknownType(ValueError):
    """An argument type this module does not write down (the entry is left out)."""


# --- argument types to JSON and back ------------------------------------------------------

def encode(t) -> object:
    """A Numba argument type as JSON-able lists; ``UnknownType`` for any other kind."""
    if isinstance(t, types.Array):
        return ["array", encode(t.dtype), t.ndim, t.layout, bool(not t.mutable), bool(t.aligned)]
    if isinstance(t, types.UniTuple):
        return ["unituple", encode(t.dtype), t.count]
    if isinstance(t, types.Tuple):
        return ["tuple", [encode(a) for a in t.types]]
    if isinstance(t, types.FunctionType):
        sig = t.signature
        return ["function", encode(sig.return_type), [encode(a) for a in sig.args]]
    if str(t) in _SCALARS and _SCALARS[str(t)] == t:
        return str(t)
    raise UnknownType(str(t))


def decode(obj):
    """The inverse of :func:`encode`."""
    if isinstance(obj, str):
        return _SCALARS[obj]
    kind = obj[0]
    if kind == "array":
        _, dtype, ndim, layout, readonly, aligned = obj
        return types.Array(decode(dtype), ndim, layout, readonly=readonly, aligned=aligned)
    if kind == "unituple":
        return types.UniTuple(decode(obj[1]), obj[2])
    if kind == "tuple":
        return types.Tuple([decode(a) for a in obj[1]])
    if kind == "function":
        return types.FunctionType(decode(obj[1])(*[decode(a) for a in obj[2]]))
    raise UnknownType(repr(obj))


# --- recording ------------------------------------------------------------------------------

def _record_here(scene_name: str, steps: int) -> list:
    """The top-level compiles of a scene's set-up and first ``steps`` steps in this process,
    in order: ``[module, qualname, [encoded argument types], seconds]`` each (the compile's
    wall time here, by which ``compile_in_processes`` orders the list, longest first)."""
    from numba.core import event

    order = []

    class Listener(event.Listener):
        depth = 0

        def on_start(self, ev):
            if Listener.depth == 0:
                order.append([ev.data["dispatcher"], tuple(ev.data["args"]), time.perf_counter()])
            Listener.depth += 1

        def on_end(self, ev):
            Listener.depth -= 1
            if Listener.depth == 0:
                order[-1][2] = time.perf_counter() - order[-1][2]

    event.register("numba:compile", Listener())
    from .scene import load_scene
    from .simulation import Simulation

    sim = Simulation(load_scene(scene_name), threads=1)
    for _ in range(steps):
        sim.step()
    out = []
    for disp, args, seconds in order:
        try:
            out.append([disp.py_func.__module__, disp.py_func.__qualname__, [encode(a) for a in args],
                        round(seconds, 2)])
        except UnknownType:
            continue
    return out


def record(path: Path = SIGNATURES) -> dict:
    """Record every profile, each in a fresh process with an empty Numba cache, and write
    ``path``. Returns the lists."""
    import tempfile

    lists = {}
    for profile, scene_name in PROFILES.items():
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache, **{ENV_SWITCH: "0"})
            res = subprocess.run([sys.executable, "-m", "rheosph.warmup", "_record", scene_name],
                                 env=env, check=True, capture_output=True, text=True)
            lists[profile] = json.loads(res.stdout.splitlines()[-1])
    _write(path, lists)
    return lists


def _write(path: Path, lists: dict) -> None:
    """The list file, one kernel a line (readable diffs)."""
    rows = [f'{{"profiles": {json.dumps(PROFILES)}, "steps": {RECORD_STEPS}, "kernels": {{']
    for k, (profile, entries) in enumerate(lists.items()):
        rows.append(f" {json.dumps(profile)}: [")
        rows += [f"  {json.dumps(e)}," for e in entries[:-1]] + [f"  {json.dumps(e)}" for e in entries[-1:]]
        rows.append(" ]," if k < len(lists) - 1 else " ]")
    path.write_text("\n".join(rows) + "\n}}\n")


# --- compiling ------------------------------------------------------------------------------

def load_list(profile: str, path: Path = SIGNATURES) -> list:
    """The shipped list of a profile (empty when the file or the profile is missing)."""
    try:
        return json.loads(path.read_text())["kernels"].get(profile, [])
    except (OSError, ValueError, KeyError):
        return []


def _resolve(entry):
    """(dispatcher, argument types) of a list entry; None when it no longer resolves."""
    module, qualname, args = entry[:3]
    try:
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
        sig = tuple(decode(a) for a in args)
    except (ImportError, AttributeError, UnknownType, KeyError, TypeError, ValueError):
        return None
    return (obj, sig) if hasattr(obj, "compile") and hasattr(obj, "py_func") else None


def longest_first(entries) -> list:
    """The entries in the order the compiling processes take them: by recorded seconds, the
    longest first (1 s where the list has none; list order among equals), so that the last
    ones to start are short and the processes end close together."""
    seconds = [e[3] if len(e) > 3 else 1.0 for e in entries]
    return [entries[i] for i in sorted(range(len(entries)), key=lambda i: (-seconds[i], i))]


def compile_entries(entries, progress=None) -> int:
    """Compile (or load from the cache) each entry; the number that compiled. An entry that
    fails to resolve or to compile is skipped: the run that needs it compiles it itself.
    ``progress(done, total)`` is called after each."""
    done = 0
    for k, entry in enumerate(entries):
        target = _resolve(entry)
        if target is not None:
            try:
                target[0].compile(target[1])
                done += 1
            except Exception:  # noqa: BLE001 - a stale entry must never stop a run
                pass
        if progress is not None:
            progress(k + 1, len(entries))
    return done


def is_cached(entry) -> bool:
    """Whether Numba's cache holds this entry already (False when it cannot tell)."""
    target = _resolve(entry)
    if target is None:
        return False
    disp, sig = target
    if sig in disp.overloads:
        return True
    try:  # the lookup Numba itself makes before compiling (not public API: guarded)
        return disp._cache.load_overload(sig, disp.targetctx) is not None
    except Exception:  # noqa: BLE001
        return False


# --- compiling in other processes ------------------------------------------------------------

_cold = {}
_prepared = set()  # the profiles this process has made sure of (``compile_elsewhere``)


def profile_for(scene) -> str:
    """The profile whose kernels ``scene`` compiles: ``"implicit"`` when its viscosity is
    solved implicitly, ``"implicit-periodic"`` when it is and an axis of the domain is
    periodic (the pair kernels are compiled for the periodic minimum image there, the
    channels and Couette cells of validation and of ``rheosph.rheometer``), ``"explicit"``
    otherwise."""
    from .viscosity import solves_implicitly

    implicit = solves_implicitly(scene.viscosity, scene.material, float(scene.particles.h),
                                 scene.time.largest_step, scene.solver == "implicit")
    if not implicit:
        return "explicit"
    periodic = scene.domain is not None and any(scene.domain.periodic)
    return "implicit-periodic" if periodic else "implicit"


def is_cold(profile: str, path: Path = SIGNATURES) -> bool:
    """Whether Numba's cache lacks the kernels of ``profile`` (of the list file ``path``; its
    last one is checked, and the answer kept for the process)."""
    if (profile, path) not in _cold:
        entries = load_list(profile, path)
        _cold[profile, path] = bool(entries) and not is_cached(entries[-1])
    return _cold[profile, path]


def compile_elsewhere(profile: str, path: Path = SIGNATURES) -> int:
    """When Numba's cache lacks ``profile``'s kernels (``is_cold``, asked once per profile and
    process; ``path``: the list file), compile them in ``usable_cores()`` other processes
    (``compile_in_processes``) and wait for them: this process then loads them from the
    cache. Nothing happens when the cache is warm, a second time for a profile, or with
    ``RHEOSPH_COMPILE_WORKER=0`` (the run then compiles what it calls). Returns the number of
    processes that ran."""
    if (profile, path) in _prepared or os.environ.get(ENV_SWITCH, "1") == "0":
        return 0
    _prepared.add((profile, path))
    if not is_cold(profile, path):
        return 0
    n = usable_cores()
    compile_in_processes(load_list(profile, path), n)
    return n


def compile_in_processes(entries, n: int, progress=None) -> int:
    """Compile ``entries`` in ``n`` other processes and wait for them: each process is handed
    one entry at a time, the next of ``longest_first``, as soon as it reports the last one
    done, so a process that drew long kernels takes fewer. (A fixed split by the recorded
    seconds left one of two processes 29.2 s and the other 23.9 s of the implicit column's
    list on an AMD EPYC of family 26: a kernel's recorded seconds include the device
    functions it compiled first, which another process compiles again.) An entry whose
    process dies is left to the run. ``progress(done, total)`` is called after each entry.
    Returns the number of entries reported done."""
    entries = longest_first(list(entries))
    pending = iter(entries)
    lock = threading.Lock()
    done = 0

    def feed(proc):
        nonlocal done
        try:
            while True:
                with lock:
                    entry = next(pending, None)
                if entry is None:
                    break
                proc.stdin.write(json.dumps(entry) + "\n")
                proc.stdin.flush()
                if not proc.stdout.readline():  # the process is gone
                    break
                with lock:
                    done += 1
                    if progress is not None:
                        progress(done, len(entries))
        except OSError:  # its pipe broke: the process is gone
            pass
        finally:
            try:
                proc.stdin.close()
            except OSError:
                pass

    procs = [_spawn() for _ in range(max(1, int(n)))]
    feeders = [threading.Thread(target=feed, args=(p,), daemon=True) for p in procs]
    try:
        for t in feeders:
            t.start()
        for t in feeders:
            t.join()
        for p in procs:
            p.wait()
    finally:  # interrupted (Ctrl-C): no compiler left behind; Numba writes each file under a temporary name first
        for p in procs:
            if p.poll() is None:
                p.terminate()
    return done


def _spawn():
    """``python -m rheosph.warmup _serve`` in the background, reading entries on its stdin,
    starting no worker itself."""
    return subprocess.Popen([sys.executable, "-m", "rheosph.warmup", "_serve"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, bufsize=1,
                            env=dict(os.environ, **{ENV_SWITCH: "0"}))


def _serve(lines, out) -> None:
    """A compiling process: for each JSON entry in ``lines``, compile it (``compile_entries``)
    and write a line to ``out``."""
    for line in lines:
        compile_entries([json.loads(line)])
        out.write("done\n")
        out.flush()


def _all_entries() -> list:
    """Every profile's entries, each once, in the order of the profiles."""
    entries, seen = [], set()
    for profile in PROFILES:
        for e in load_list(profile):
            key = json.dumps(e[:3])
            if key not in seen:
                seen.add(key)
                entries.append(e)
    return entries


def compile_everything(processes: int, progress=None) -> int:
    """``rheosph warmup``: every profile's kernels, compiled in ``processes`` other processes
    (``compile_in_processes``; ``progress(done, total)`` after each). Returns the number of
    entries."""
    entries = _all_entries()
    compile_in_processes(entries, processes, progress)
    return len(entries)


def _main(argv) -> int:
    cmd = argv[0] if argv else "record"
    if cmd == "record":
        lists = record()
        print(", ".join(f"{k}: {len(v)} kernels" for k, v in lists.items()), f"-> {SIGNATURES}")
    elif cmd == "_record":
        print(json.dumps(_record_here(argv[1], RECORD_STEPS)))
    elif cmd == "_serve":  # entries on stdin, one JSON line each (``compile_in_processes``)
        _serve(sys.stdin, sys.stdout)
    else:
        print(f"unknown command {cmd!r}: record", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
