"""Checkpoints, bit-exact resume, signals, failures and safe outputs (issue 16).

Tiny scenes (a few hundred particles, tens of steps): the point is the bookkeeping, not the
physics. Subprocess tests run ``python -m rheosph.cli.main`` as a batch job would and kill
it; in-process tests call ``rheosph.cli.main.main``.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import rheosph
from rheosph.cli import main as cli_main
from rheosph.cli import run as cli_run
from rheosph.io import read_polydata
from rheosph.io.checkpoint import list_checkpoints, read_checkpoint, write_checkpoint
from rheosph.scene import load_scene
from rheosph.simulation import Simulation
from tiny_scene import TINY, to_toml

PKG_ROOT = str(Path(list(rheosph.__path__)[0]).resolve().parent)

@pytest.fixture
def tiny(tmp_path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(to_toml(TINY))
    return path


def _frames(out: Path) -> list[str]:
    return [d.get("file") for d in ET.parse(out / "series.pvd").getroot().iter("DataSet")]


def _steps(out: Path) -> list[int]:
    lines = (out / "stats.csv").read_text().splitlines()
    if not lines:
        return []
    col = lines[0].split(",").index("step")
    return [int(line.split(",")[col]) for line in lines[1:]]


def _same_frames(a: Path, b: Path) -> None:
    fa, fb = _frames(a), _frames(b)
    assert fa == fb and fa
    for f in fa:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


def cli(*args: str, threads: int = 1) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = PKG_ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_NUM_THREADS"] = str(threads)
    env.pop("RHEOSPH_DEBUG", None)
    return subprocess.Popen([sys.executable, "-m", "rheosph.cli.main", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(predicate, proc, timeout=120.0) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended before it could be signalled: {proc.communicate()}")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError("timed out")
        time.sleep(0.01)


# --------------------------------------------------------------------------------------
# in-process: the state round trip
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("overrides", [
    [],  # water: explicit viscosity, the projection without warm start
    # implicit viscosity, a tight eta so that the warm start acts (without the projection's
    # saved stiffness the resumed run differs at once; without the Verlet lists too, measured)
    ["material.viscosity=0.05", "pressure.warm_start=true", "neighbors.skin=0.3", "pressure.eta=1e-5",
     "neighbors.sort_every=7"],
], ids=["water", "viscous-warm"])
def test_restore_continues_bit_for_bit(tiny, tmp_path, overrides):
    """A Simulation restored from a checkpoint file steps exactly as the original: every
    particle field equal to the bit after every one of 25 further steps (Verlet lists kept
    and rebuilt, re-sorts every 4 steps)."""
    scene = load_scene(tiny, overrides)
    a = Simulation(scene)
    for _ in range(15):
        a.step()
    path = write_checkpoint(tmp_path / "ck", a.checkpoint_state(), {"note": "test"}, a.step_count)
    arrays, meta = read_checkpoint(path)
    assert meta["format"] == "rheosph-checkpoint" and meta["note"] == "test"
    b = Simulation(scene)
    b.restore_state(arrays)
    assert (b.time, b.dt, b.step_count) == (a.time, a.dt, a.step_count)
    searches = a._stepper.search.searches
    for _ in range(25):
        a.step()
        b.step()
        for f in a.particles.fields:
            assert np.array_equal(getattr(a.particles, f.name), getattr(b.particles, f.name)), f.name
    assert a._stepper.search.searches > searches  # the lists were rebuilt on the way
    assert np.array_equal(a.boundary.p, b.boundary.p)


def test_restore_refuses_another_scene(tiny, tmp_path):
    a = Simulation(load_scene(tiny))
    state = a.checkpoint_state()
    with pytest.raises(ValueError, match="fluid particles"):
        Simulation(load_scene(tiny, ["fluid.0.max=[0.2, 0.3, 0.3]"])).restore_state(state)
    with pytest.raises(ValueError, match="wall particles differ"):
        Simulation(load_scene(tiny, ["boundary.0.max=[0.9, 0.3, 0.6]"])).restore_state(state)


# --------------------------------------------------------------------------------------
# subprocess: SIGKILL and SIGTERM
# --------------------------------------------------------------------------------------


#: thread counts of the SIGKILL test: 1 in the suite (two runs at once with 2 threads each on a
#: 2-core machine took 60 s instead of 5); RHEOSPH_TEST_THREADS=1,2 adds more
THREADS = [int(t) for t in os.environ.get("RHEOSPH_TEST_THREADS", "1").split(",")]


@pytest.mark.slow
@pytest.mark.parametrize("threads", THREADS)
def test_sigkill_then_resume_gives_the_same_frames(tiny, tmp_path, threads):
    """Kill -9 a run after its second checkpoint, resume it: the frames (particle arrays
    and all) are the bytes of an uninterrupted run with the same thread count; stats.csv
    has every step once."""
    full, cut = tmp_path / "full", tmp_path / "cut"
    ref = cli("run", str(tiny), "--out", str(full), "-q", threads=threads)
    proc = cli("run", str(tiny), "--out", str(cut), "-q", threads=threads)
    _wait_for(lambda: len(list_checkpoints(cut / "checkpoints")) >= 2, proc)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    assert ref.wait(timeout=300) == 0, ref.communicate()
    again = cli("run", str(tiny), "--out", str(cut), "-q", "--resume", threads=threads)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    _same_frames(full, cut)
    steps = _steps(cut)
    assert steps == list(range(len(steps))) and steps == _steps(full)
    assert not list(cut.rglob(".*.tmp"))


def test_sigterm_writes_a_checkpoint_and_exits_75(tiny, tmp_path):
    out = tmp_path / "o"
    proc = cli("run", str(tiny), "--out", str(out), "-q", "--set", "output.checkpoint_interval=0")
    _wait_for(lambda: (out / "stats.csv").is_file() and len(_steps(out)) >= 5, proc)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == cli_run.EXIT_STOPPED, err
    assert "SIGTERM" in err and "--resume" in err and "Traceback" not in err
    (path,) = list_checkpoints(out / "checkpoints")
    arrays, meta = read_checkpoint(path)
    assert meta["step"] == len(_steps(out)) == meta["outputs"]["stats_rows"]
    assert meta["time"] == float(arrays["sim/clock"][0])


# --------------------------------------------------------------------------------------
# in-process: damaged checkpoints, failures, full disks, refusals
# --------------------------------------------------------------------------------------


def _main(*args) -> int:
    return cli_main.main(["run", *map(str, args), "-q"])


def test_truncated_newest_checkpoint_falls_back(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    assert _main(tiny, "--out", out, "--until", "0.16") == 0
    ckpts = list_checkpoints(out / "checkpoints")
    assert len(ckpts) == 3  # t = 0.05, 0.1, 0.15 and the end; keep_checkpoints = 3
    newest = ckpts[-1]
    newest.write_bytes(newest.read_bytes()[: newest.stat().st_size // 2])
    capsys.readouterr()
    assert _main(tiny, "--out", out, "--resume", "--until", "0.2") == 0
    err = capsys.readouterr().err
    assert f"skipping checkpoint {newest.name}" in err
    steps = _steps(out)
    assert steps == list(range(len(steps)))
    assert all((out / f).is_file() for f in _frames(out))


def test_resume_removes_the_temporary_file_of_a_frame_a_killed_run_was_writing(tiny, tmp_path):
    """A SIGKILL during a frame write leaves ``frames/.frame_N.vtp.XXXX.tmp`` (seen once in the
    SIGKILL test above): the resume removes it, as --overwrite does."""
    out = tmp_path / "o"
    assert _main(tiny, "--out", out, "--until", "0.1") == 0
    stale = [out / "frames" / ".frame_00099.vtp.abcd1234.tmp", out / ".series.pvd.abcd1234.tmp"]
    for p in stale:
        p.write_bytes(b"half a frame")
    assert _main(tiny, "--out", out, "--resume", "--until", "0.15") == 0
    assert not any(p.exists() for p in stale)
    assert not list(out.rglob(".*.tmp"))


class _NaNAt:
    """Make real Simulations whose velocity turns NaN after the step ending past ``t`` (only
    in the first ``times`` simulations made)."""

    def __init__(self, t: float, times: int = 99):
        self.t, self.times, self.made = t, times, 0

    def __call__(self, scene, threads="auto"):
        sim = Simulation(scene, threads=threads)
        self.made += 1
        if self.made <= self.times:
            step = sim.step

            def poisoned(*a, **k):
                if sim.time >= self.t:
                    sim.particles.v[3, 1] = np.nan
                return step(*a, **k)

            sim.step = poisoned
        return sim


def test_injected_nan_stops_with_exit_3_and_keeps_frames(tiny, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_run, "_make_simulation", _NaNAt(0.07))
    out = tmp_path / "o"
    assert _main(tiny, "--out", out) == cli_run.EXIT_SIMULATION
    err = capsys.readouterr().err.replace("\n", "")
    assert "simulation failed at step" in err and "NaN" in err and "(t = 0.07" in err
    assert "checkpoint" in err and "t = 0.05" in err
    frames = _frames(out)
    assert len(frames) == 4  # t = 0, 0.02, 0.04, 0.06
    for f in frames:
        assert np.isfinite(read_polydata(out / f)[0]).all()
    assert len(list_checkpoints(out / "checkpoints")) == 1


def test_retry_smaller_dt_restarts_from_the_checkpoint(tiny, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli_run, "_make_simulation", _NaNAt(0.07, times=2))  # fails twice
    out = tmp_path / "o"
    assert _main(tiny, "--out", out, "--until", "0.1", "--retry-smaller-dt") == 0
    err = capsys.readouterr().err
    assert "retry 1 of 3 from checkpoint checkpoint_" in err and "(t = 0.05" in err
    assert "retry 2 of 3" in err and "x 0.25 of the scene's" in err
    steps = _steps(out)
    assert steps == list(range(len(steps)))
    config = json.loads((out / "config.json").read_text())
    assert config["run"]["retries"] == 2 and config["scene"]["time"]["dt_max"] == 0.25 * TINY["time"]["dt_max"]


def test_unconverged_solver_fails_the_run(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    code = _main(tiny, "--out", out, "--set", "pressure.min_iterations=1", "--set", "pressure.max_iterations=1",
                 "--set", "pressure.eta=1e-9", "--set", "pressure.max_unconverged_steps=3")
    assert code == cli_run.EXIT_SIMULATION
    err = capsys.readouterr().err.replace("\n", "")
    assert "pressure projection stopped at pressure.max_iterations = 1 with a density error" in err
    assert "3 steps in a row" in err
    assert len(_steps(out)) == 2  # the third step fails


def test_disk_full_is_reported_with_what_was_kept(tiny, tmp_path, monkeypatch, capsys):
    import rheosph.io.writer as writer

    real = writer.write_polydata
    calls = []

    def fill(path, *a, **k):
        calls.append(path)
        if len(calls) == 4:  # boundary.vtp, frames 0 and 1, then the disk is full
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(writer, "write_polydata", fill)
    out = tmp_path / "o"
    assert _main(tiny, "--out", out) == cli_run.EXIT_OUTPUT
    err = capsys.readouterr().err.replace("\n", "")
    assert "the disk is full" in err and "2 frames" in err and "--resume" in err
    assert len(_frames(out)) == 2 and not list(out.rglob(".*.tmp"))


def test_stats_row_never_left_partial(tmp_path, monkeypatch):
    from rheosph.io.stats import StatsWriter

    w = StatsWriter(tmp_path / "s.csv")
    w.write_row({"a": 1, "b": 2})
    real = w._file.write

    def half_then_full(data):
        real(data[: len(data) // 2])  # the disk fills up in the middle of the row
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(w._file, "write", half_then_full)
    with pytest.raises(OSError):
        w.write_row({"a": 333, "b": 444})
    monkeypatch.undo()
    w.write_row({"a": 5, "b": 6})  # space again
    w.close()
    assert (tmp_path / "s.csv").read_text().splitlines() == ["a,b", "1,2", "5,6"]
    w = StatsWriter(tmp_path / "s.csv", keep_rows=1)  # a resume keeps the header and 1 row
    w.write_row({"a": 7, "b": 8})
    w.close()
    assert (tmp_path / "s.csv").read_text().splitlines() == ["a,b", "1,2", "7,8"]


def test_output_folder_of_another_run_is_refused(tiny, tmp_path, capsys):
    out = tmp_path / "o"
    assert _main(tiny, "--out", out, "--max-steps", "3") == 0
    before = sorted(p.name for p in (out / "frames").iterdir())
    assert _main(tiny, "--out", out, "--max-steps", "3") == 2
    err = capsys.readouterr().err.replace("\n", "")
    assert "holds another run" in err and "--overwrite" in err
    assert sorted(p.name for p in (out / "frames").iterdir()) == before
    assert _main(tiny, "--out", out, "--max-steps", "3", "--overwrite") == 0
    assert _main(tiny, "--out", out, "--resume", "--overwrite") == 2
    assert _main(tiny, "--out", out, "--resume", "--set", "particles.spacing=0.04") == 2
    assert "particles.spacing" in capsys.readouterr().err


@pytest.mark.parametrize("overrides, words", [
    (["particles.spacing=1e-5"], ["needs about", "--set particles.spacing="]),
    (["fluid.0.min=[1.0, 0.0, 0.0]", "fluid.0.max=[1.3, 0.3, 0.3]"], ["fluid.0", "lies outside", "boundary.0"]),
    (["fluid.0.max=[0.3, 0.5, 0.3]"], ["fluid.0", "reaches into the walls", "along y"]),
    (["time.mode=fixed", "time.dt=0.05"], ["time.dt", "CFL limit", "--set time.dt="]),
    (["output.intervl=0.1"], ["output.intervl: unknown field", "did you mean interval?"]),
])
def test_hostile_scenes_exit_2_with_a_message(tiny, tmp_path, capsys, overrides, words):
    args = [a for o in overrides for a in ("--set", o)]
    assert _main(tiny, "--out", tmp_path / "o", *args) == 2
    err = capsys.readouterr().err.replace("\n", " ")
    assert all(w in err for w in words), err
    assert "Traceback" not in err


def test_open_mesh_is_refused_unless_closed_false(tiny, tmp_path, capsys):
    import trimesh

    mesh = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    mesh.faces = mesh.faces[:-2]  # a hole
    mesh.export(tmp_path / "open.obj")
    args = ["--set", 'boundary.1={type = "mesh", path = "' + str(tmp_path / "open.obj") + '", '
            'translate = [0.6, 0.15, 0.1]}', "--max-steps", "1"]
    assert _main(tiny, "--out", tmp_path / "o", *args) == 2
    assert "not watertight" in capsys.readouterr().err.replace("\n", "")
    args[1] = args[1].replace("}", ", closed = false}")
    assert _main(tiny, "--out", tmp_path / "o2", *args) == 0
