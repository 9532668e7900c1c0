"""The ``rheosph`` command line: exit statuses, messages, the output folder.

Subprocess tests run ``python -m rheosph.cli.main`` as a user would. In-process
tests replace the scene loader and the Simulation by small fakes, so the error
paths (exit 1/3/130) are tested without the solver. One end-to-end test runs the
default scene and is skipped while ``rheosph.simulation`` does not import.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

if importlib.util.find_spec("rheosph") is None:  # running from a checkout, not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import rheosph  # noqa: E402
from rheosph.cli import main as cli_main  # noqa: E402
from rheosph.cli import run as cli_run  # noqa: E402
from rheosph.cli.progress import RunMonitor  # noqa: E402
from rheosph.errors import SceneError, SimulationError  # noqa: E402

#: the folder that holds the imported rheosph package, for the subprocesses
PKG_ROOT = str(Path(list(rheosph.__path__)[0]).resolve().parent)



def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = PKG_ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("RHEOSPH_DEBUG", None)
    env["COLUMNS"] = "200"
    return subprocess.run(
        [sys.executable, "-m", "rheosph.cli.main", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


# --------------------------------------------------------------------------------------
# subprocess: what a user sees
# --------------------------------------------------------------------------------------


def test_version(tmp_path):
    r = cli("--version", cwd=tmp_path)
    assert r.returncode == 0
    assert r.stdout.strip() == f"rheosph {rheosph.__version__}"


def test_scenes_lists_default(tmp_path):
    (tmp_path / "scenes" / "paper").mkdir(parents=True)
    (tmp_path / "scenes" / "paper" / "fig9.toml").write_text('name = "fig 9"\n')
    r = cli("scenes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "default" in r.stdout.split()
    assert "fig9.toml" in r.stdout


BAD_SCENE = """
name = "bad"
[[fluid]]
shape = "box"
min = [0.0, 0.0, 0.0]
max = [0.2, 0.2, 0.2]
[time]
cfl = 5
"""


def test_bad_scene_exits_2_without_traceback(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text(BAD_SCENE)
    r = cli("run", str(scene), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "cfl" in r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_unknown_set_key_exits_2(tmp_path):
    r = cli("run", "--set", "time.no_such_key=1", "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "no_such_key" in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_until_is_a_usage_error(tmp_path):
    r = cli("run", "--until", "-1", cwd=tmp_path)
    assert r.returncode == 2
    assert "--until" in r.stderr


def test_end_to_end_default_scene(tmp_path):
    out = tmp_path / "run"
    r = cli("run", "--out", str(out), "--until", "0.02", cwd=tmp_path, timeout=600)
    assert r.returncode == 0, (r.stdout, r.stderr)
    with open(out / "stats.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and float(rows[-1]["t"]) >= 0.02 - 1e-9
    assert [int(r["step"]) for r in rows] == sorted(int(r["step"]) for r in rows)
    series = ET.parse(out / "series.pvd").getroot()
    files = [d.get("file") for d in series.iter("DataSet")]
    assert files and files[0] == "frames/frame_00000.vtp"
    assert all((out / f).is_file() for f in files)
    assert (out / "boundary.vtp").is_file()
    config = json.loads((out / "config.json").read_text())
    assert config["rheosph_version"] == rheosph.__version__
    assert config["scene"]["time"]["end"] > 0
    assert "output folder" in r.stdout


# --------------------------------------------------------------------------------------
# in-process, with a fake scene and a fake Simulation
# --------------------------------------------------------------------------------------


@dataclass
class FakeStats:
    step: int
    t: float
    dt: float

    def to_row(self) -> dict:
        return {"step": self.step, "t": self.t, "dt": self.dt, "pressure_iterations": 2,
                "density_error_avg": 1e-3, "density_error_max": 4e-3}


class FakeScene:
    def __init__(self, name="Fake Scene #1", end=0.05, interval=0.01):
        self.name = name
        self.time = SimpleNamespace(end=end)
        self.output = SimpleNamespace(interval=interval, fields=["velocity", "density"])

    def model_dump(self, mode="python"):
        return {"name": self.name, "time": {"end": self.time.end}}


class FakeParticles:
    def __init__(self, n=12):
        self.x = np.zeros((n, 3))
        self.v = np.ones((n, 3))
        self.rho = np.full(n, 1000.0)
        self.n = n

    def point_data(self, names):
        return {k: {"velocity": self.v, "density": self.rho}[k] for k in names}


class FakeSimulation:
    """Steps of 0.004 s; ``fail`` = (step, exception) raises it at that step."""

    fail: tuple | None = None

    def __init__(self, scene):
        self.scene = scene
        self.time = 0.0
        self.step_count = 0
        self.stats = []
        self.particles = FakeParticles()
        self.boundary = SimpleNamespace(x=np.zeros((5, 3)))

    def step(self):
        if self.fail and self.step_count + 1 == self.fail[0]:
            exc = self.fail[1]
            if exc is SimulationError:
                raise SimulationError(self.step_count + 1, self.time, "NaN in velocity")
            raise exc
        self.time += 0.004
        self.step_count += 1
        self.particles.x += 0.004 * self.particles.v
        s = FakeStats(self.step_count, self.time, 0.004)
        self.stats.append(s)
        return s

    def run(self, until=None, callbacks=()):
        until = self.scene.time.end if until is None else until
        while self.time < until - 1e-12:
            stats = self.step()
            for cb in callbacks:
                cb(self, stats)


@pytest.fixture
def fake_api(monkeypatch):
    """Replace the loader and the Simulation; returns a namespace to configure failures."""
    ctl = SimpleNamespace(fail=None, scene_error=None)

    def load(source, overrides):
        if ctl.scene_error:
            raise SceneError(ctl.scene_error)
        return FakeScene()

    def make(scene, threads="auto"):
        sim = FakeSimulation(scene)
        sim.fail = ctl.fail
        return sim

    monkeypatch.setattr(cli_run, "_load_scene", load)
    monkeypatch.setattr(cli_run, "_make_simulation", make)
    monkeypatch.setattr(cli_run, "_cold_cache", lambda scene: False)  # FakeScene has no viscosity to profile
    monkeypatch.delenv("RHEOSPH_DEBUG", raising=False)
    return ctl


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_fake_ok_default_out_dir(fake_api, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert cli_main.main(["run", "--until", "0.02"]) == 0
    out = tmp_path / "runs" / "fake-scene-1"
    assert len(_rows(out / "stats.csv")) == 5
    frames = [d.get("file") for d in ET.parse(out / "series.pvd").getroot().iter("DataSet")]
    assert frames == [f"frames/frame_{i:05d}.vtp" for i in range(3)]  # t = 0, 0.012, 0.02
    assert json.loads((out / "config.json").read_text())["run"]["until"] == 0.02
    text = capsys.readouterr().out
    assert "steps" in text and "output folder" in text


def test_run_fake_quiet(fake_api, tmp_path, capsys):
    assert cli_main.main(["run", "--quiet", "--out", str(tmp_path / "q")]) == 0
    assert capsys.readouterr().out == ""
    assert len(_rows(tmp_path / "q" / "stats.csv")) == 13  # 0.05 / 0.004 -> 13 steps


def test_run_scene_error_exit_2(fake_api, tmp_path, capsys):
    fake_api.scene_error = "time.cfl: must be <= 1 [got 5]"
    assert cli_main.main(["run", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "time.cfl" in err and "[got 5]" in err  # printed verbatim, not as rich markup


def test_run_simulation_error_exit_3_keeps_outputs(fake_api, tmp_path, capsys):
    fake_api.fail = (6, SimulationError)
    out = tmp_path / "o"
    assert cli_main.main(["run", "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "step 6" in err and "NaN in velocity" in err
    assert f"frames written so far are kept in {out}" in err.replace("\n", "")
    assert len(_rows(out / "stats.csv")) == 5
    files = [d.get("file") for d in ET.parse(out / "series.pvd").getroot().iter("DataSet")]
    assert len(files) == 3 and all((out / f).is_file() for f in files)  # t = 0, 0.012, 0.02


def test_run_interrupt_exit_130(fake_api, tmp_path, capsys):
    fake_api.fail = (4, KeyboardInterrupt)
    out = tmp_path / "o"
    assert cli_main.main(["run", "--out", str(out)]) == 130
    assert "outputs kept" in capsys.readouterr().err
    assert len(_rows(out / "stats.csv")) == 3


def test_run_unexpected_error_exit_1_and_debug(fake_api, tmp_path, capsys, monkeypatch):
    fake_api.fail = (2, RuntimeError("solver exploded\nsecond line"))
    assert cli_main.main(["run", "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "RuntimeError: solver exploded" in err and "second line" not in err
    assert "RHEOSPH_DEBUG=1" in err and "Traceback" not in err
    monkeypatch.setenv("RHEOSPH_DEBUG", "1")
    with pytest.raises(RuntimeError, match="solver exploded"):
        cli_main.main(["run", "--out", str(tmp_path / "o2"), "--quiet"])


def test_progress_is_throttled():
    class CountingProgress:
        updates = 0

        def add_task(self, *a, **k):
            return 0

        def update(self, *a, **k):
            self.updates += 1

    prog = CountingProgress()
    mon = RunMonitor(100, 0.0, 1.0, progress=prog, max_refresh_hz=10)
    sim = SimpleNamespace(time=0.0)
    for i in range(5000):  # far faster than 10 per second
        sim.time = i * 1e-4
        mon(sim, FakeStats(i + 1, sim.time, 1e-4))
    assert mon.steps == 5000 and mon.pressure_iterations == 10000
    assert mon.density_error_max == 4e-3
    assert 1 <= prog.updates <= 5


def test_slugify():
    assert cli_run.slugify("Dam Break (3D) v2") == "dam-break-3d-v2"
    assert cli_run.slugify("***") == "scene"


def test_progress_bar_renders():
    import io

    from rich.console import Console

    from rheosph.cli.progress import make_progress

    buf = io.StringIO()
    progress = make_progress(Console(file=buf, force_terminal=True, width=200))
    mon = RunMonitor(12, 0.0, 0.02, progress=progress, description="fake", max_refresh_hz=1e9)
    sim = SimpleNamespace(time=0.0)
    with progress:
        for i in range(5):
            sim.time = (i + 1) * 0.004
            mon(sim, FakeStats(i + 1, sim.time, 0.004))
        mon.finish()
    text = buf.getvalue()
    assert "100%" in text and "dt 4.00e-03 s" in text and "rho-err 0.100 %" in text
    assert "particles/s" in text
    Console(file=buf, width=120).print(mon.summary("runs/x"))
    assert "max density error" in buf.getvalue() and "0.400 %" in buf.getvalue()
