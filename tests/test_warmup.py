"""rheosph.warmup: the shipped list of kernels is the one the code compiles, its types
survive the trip through JSON, and a background process's compile is what a later process
loads from Numba's cache."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import rheosph
from rheosph import warmup

SRC = str(Path(rheosph.__file__).resolve().parents[1])


def _run(code, env=None, timeout=300):
    env = dict(os.environ if env is None else env, PYTHONPATH=SRC + os.pathsep + (env or {}).get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env,
                       timeout=timeout)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip().splitlines()[-1]


def test_every_shipped_type_decodes_and_encodes_back():
    entries = [e for p in warmup.PROFILES for e in warmup.load_list(p)]
    assert len(entries) > 20
    for module, qualname, args, seconds in entries:
        assert [warmup.encode(warmup.decode(a)) for a in args] == args, (module, qualname)
        assert seconds >= 0.0


def test_the_compiling_processes_take_the_longest_kernels_first():
    """Every entry once, by recorded seconds from the longest, list order among equals;
    entries without seconds count one each."""
    for profile in warmup.PROFILES:
        entries = warmup.load_list(profile)
        order = warmup.longest_first(entries)
        assert sorted(json.dumps(e) for e in order) == sorted(json.dumps(e) for e in entries)
        seconds = [e[3] for e in order]
        assert seconds == sorted(seconds, reverse=True), profile
        for a, b in zip(order, order[1:]):
            if a[3] == b[3]:
                assert entries.index(a) < entries.index(b)
    mixed = [["m", "a", [], 0.5], ["m", "b", []], ["m", "c", [], 2.0], ["m", "d", []]]
    assert [e[1] for e in warmup.longest_first(mixed)] == ["c", "b", "d", "a"]


def test_unknown_argument_types_are_refused():
    from numba.core import types

    with pytest.raises(warmup.UnknownType):
        warmup.encode(types.complex128)
    with pytest.raises(warmup.UnknownType):
        warmup.decode(["set", "int64"])


@pytest.mark.parametrize("profile", sorted(warmup.PROFILES))
def test_the_shipped_list_is_what_the_scene_compiles(profile):
    """In a fresh process (the test suite's cache, warm): the profile's scene sets up and
    takes its first steps; every listed kernel was called with its listed types, and every
    parallel kernel called is listed. Rerun ``python -m rheosph.warmup record`` when this
    fails after a change of a kernel or of what it is passed."""
    out = _run(f"""
        import json, sys
        from rheosph import warmup, Simulation, load_scene
        sim = Simulation(load_scene({warmup.PROFILES[profile]!r}), threads=1)
        for _ in range(warmup.RECORD_STEPS):
            sim.step()
        used = []
        for name, mod in list(sys.modules.items()):
            if not name.startswith("rheosph"):
                continue
            for obj in list(vars(mod).values()):
                if hasattr(obj, "py_func") and hasattr(obj, "signatures") and obj.py_func.__module__ == name:
                    par = bool(obj.targetoptions.get("parallel"))
                    for sig in obj.signatures:
                        try:
                            used.append([name, obj.py_func.__qualname__, [warmup.encode(a) for a in sig], par])
                        except warmup.UnknownType:
                            pass
        print(json.dumps(used))
    """, env=dict(os.environ, RHEOSPH_COMPILE_WORKER="0"))
    used = json.loads(out)
    called = {json.dumps(u[:3]) for u in used}
    listed = {json.dumps(e[:3]) for e in warmup.load_list(profile)}
    assert listed <= called, sorted(listed - called)
    parallel = {json.dumps(u[:3]) for u in used if u[3]}
    assert parallel <= listed, sorted(parallel - listed)


def test_a_compile_in_another_process_is_loaded_from_the_cache_by_the_next(tmp_path, monkeypatch):
    """Two compiling processes share a list of three kernels (and one that does not resolve):
    every entry is reported done, and a later process finds the three in Numba's cache."""
    (tmp_path / "warm_probe.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def total(a):
            return a.sum() * 2.0

        @njit(cache=True)
        def first(a):
            return a[0] + 1.0

        @njit(cache=True)
        def last(a):
            return a[-1] - 1.0
    """))
    arg = warmup.encode(__import__("numba").typeof(__import__("numpy").ones(3)))
    entries = [["warm_probe", name, [arg], sec] for name, sec in (("total", 0.2), ("first", 0.1), ("last", 0.3))]
    entries.append(["warm_probe", "gone", [arg], 0.4])
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PYTHONPATH", SRC + os.pathsep + str(tmp_path))
    calls = []
    assert warmup.compile_in_processes(entries, 2, progress=lambda done, total: calls.append((done, total))) == 4
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    out = _run("""
        import numpy as np, warm_probe
        from rheosph import warmup
        arg = warmup.encode(__import__("numba").typeof(np.ones(3)))
        cached = [warmup.is_cached(["warm_probe", n, [arg]]) for n in ("total", "first", "last")]
        print(warm_probe.total(np.ones(3)), sum(warm_probe.total.stats.cache_hits.values()), all(cached))
    """, env=dict(os.environ))
    assert out == "6.0 1 True"


def test_a_compiling_process_that_dies_leaves_its_entries_to_the_run(monkeypatch):
    """A process that exits at once (here: one that never reads its entries) ends the wait
    with nothing reported done, rather than hanging it."""
    monkeypatch.setattr(warmup, "_spawn", lambda: subprocess.Popen(
        [sys.executable, "-c", "pass"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1))
    entries = [["m", f"k{i}", [], 1.0] for i in range(5)]
    assert warmup.compile_in_processes(entries, 2) == 0


def test_no_other_process_when_switched_off_or_warm(monkeypatch):
    monkeypatch.setattr(warmup, "_prepared", set())
    monkeypatch.setenv(warmup.ENV_SWITCH, "0")
    assert warmup.compile_elsewhere("explicit") == 0
    monkeypatch.setenv(warmup.ENV_SWITCH, "1")
    monkeypatch.setattr(warmup, "_cold", {("explicit", warmup.SIGNATURES): False})
    assert warmup.compile_elsewhere("explicit") == 0


def test_rheosph_warmup_command(capsys):
    from rheosph.cli.main import main

    assert main(["warmup", "--processes", "0"]) == 2
    assert "--processes must be at least 1" in capsys.readouterr().err
    assert main(["warmup", "--processes", "1"]) == 0  # the suite's cache: loads, compiles what is missing
    n = len({json.dumps(e[:3]) for p in warmup.PROFILES for e in warmup.load_list(p)})
    assert f"{n} kernels compiled or found" in capsys.readouterr().out


#: the first run on a cold cache (``compile_elsewhere`` on a list of one kernel) and the next
#: one: the pressure solve's ``add_divergence_of_uniform`` on a fixed cloud, whose output
#: differed in the last bits between a process that compiled it and one that loaded it
#: (docs/performance.md, "The cache after a change of the sources")
FIRST_RUN = """
import json
import numpy as np
from pathlib import Path
from rheosph import warmup
from rheosph.sph.wall_pressure import add_divergence_of_uniform as kernel
rng = np.random.default_rng(1)
n, nb, k = 3000, 900, 18
x, xb = rng.random((n, 3)), rng.random((nb, 3))
fb_start = np.arange(0, n * k + 1, k, dtype=np.int64)
fb_idx = rng.integers(0, nb, n * k).astype(np.int32)
fb_f = rng.random(n * k).astype(np.float32)
bf_start = np.zeros(nb + 1, dtype=np.int64)
args = (x, xb, fb_start, fb_idx, fb_f, bf_start, np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.float32), 1.0,
        rng.random(nb), np.zeros(3), np.array([0.3, -0.2, -9.81]), np.zeros(n), np.zeros(nb))
listing = Path("LISTING")
if not listing.exists():
    entry = ["rheosph.sph.wall_pressure", "add_divergence_of_uniform", [warmup.encode(__import__("numba").typeof(a))
                                                                       for a in args]]
    listing.write_text(json.dumps({"kernels": {"probe": [entry]}}))
processes = warmup.compile_elsewhere("probe", listing)
kernel(*args)
print(json.dumps({"processes": processes, "hits": sum(kernel.stats.cache_hits.values()),
                  "out": args[12].tobytes().hex()}))
"""


def test_the_first_run_on_a_cold_cache_computes_with_the_cached_code(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != warmup.ENV_SWITCH}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    listing = str(tmp_path / "signatures.json")
    first, second = (json.loads(_run(FIRST_RUN.replace("LISTING", listing), env=env)) for _ in range(2))
    assert first["processes"] >= 1 and second["processes"] == 0
    assert first["hits"] == 1 == second["hits"]  # both loaded the kernel from the cache
    assert first["out"] == second["out"]


def test_choosing_the_profile_compiles_nothing(tmp_path):
    """On a fresh install the run asks which kernels to compile (``profile_for``) before the
    compiling processes start: the import and that question must compile no kernel, or it
    is compiled serially ahead of them (``_evaluate`` once was, at import: 0.4 s)."""
    out = _run("""
        from numba.core import event
        names = []
        class Seen(event.Listener):
            def on_start(self, ev): pass
            def on_end(self, ev): names.append(ev.data["dispatcher"].py_func.__qualname__)
        event.register("numba:compile", Seen())
        from rheosph import load_scene, warmup
        for scene in ("default", "paper/water-column-implicit", "paper/water-column-newtonian"):
            warmup.profile_for(load_scene(scene))
        print(repr(names))
    """, env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path), RHEOSPH_COMPILE_WORKER="0"))
    assert out == "[]"


def test_a_periodic_implicit_scene_takes_the_periodic_list():
    """The pair kernels of a periodic domain are other compiles than those of an open one:
    an implicit scene with a periodic axis takes the ``implicit-periodic`` list (recorded on
    the built-in ``channel``), an open one the implicit column's, an explicit one the explicit list."""
    from rheosph import load_scene

    assert warmup.profile_for(load_scene("channel")) == "implicit-periodic"
    assert warmup.profile_for(load_scene("paper/water-column-implicit")) == "implicit"
    assert warmup.profile_for(load_scene("default")) == "explicit"
    assert warmup.profile_for(load_scene("channel", overrides=["viscosity.method=explicit"])) == "explicit"

