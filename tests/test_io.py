"""Output writers: .vtp round trip, .pvd series, FrameWriter timing, stats.csv, config.json.

Every test runs on a small fake simulation with the attributes of
``rheosph.simulation.Simulation`` (time, particles.x/.point_data, boundary.x), so
the writers are tested without the solver.
"""

from __future__ import annotations

import base64
import csv
import importlib.util
import json
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

if importlib.util.find_spec("rheosph") is None:  # running from a checkout, not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from rheosph.io import (  # noqa: E402
    FrameWriter,
    StatsWriter,
    read_polydata,
    read_pvd,
    write_config,
    write_polydata,
    write_pvd,
)

# --------------------------------------------------------------------------------------
# a fake simulation with the Simulation attributes the writers use
# --------------------------------------------------------------------------------------


@dataclass
class FakeStats:
    step: int
    t: float
    dt: float
    pressure_iterations: int = 3
    density_error_avg: float = 1e-3

    def to_row(self) -> dict:
        return {
            "step": self.step,
            "t": self.t,
            "dt": self.dt,
            "pressure_iterations": self.pressure_iterations,
            "density_error_avg": self.density_error_avg,
        }


class FakeParticles:
    def __init__(self, n: int, rng):
        self.x = rng.random((n, 3))
        self.v = rng.standard_normal((n, 3))
        self.rho = 1000.0 + rng.random(n)
        self.p = rng.random(n) * 1e3
        self.n = n

    def point_data(self, names):
        table = {"velocity": self.v, "density": self.rho, "pressure": self.p}
        return {k: table[k] for k in names}


class FakeBoundary:
    def __init__(self, nb: int, rng):
        self.x = rng.random((nb, 3)) - 1.0


class FakeSim:
    def __init__(self, n: int = 20, nb: int = 7, seed: int = 0):
        rng = np.random.default_rng(seed)
        self.particles = FakeParticles(n, rng)
        self.boundary = FakeBoundary(nb, rng)
        self.time = 0.0
        self.step_count = 0
        self.stats = []

    def step(self, dt: float) -> FakeStats:
        self.particles.x += dt * self.particles.v
        self.time += dt
        self.step_count += 1
        s = FakeStats(self.step_count, self.time, dt)
        self.stats.append(s)
        return s


def advance(sim: FakeSim, dts, callbacks) -> None:
    for dt in dts:
        stats = sim.step(dt)
        for cb in callbacks:
            cb(sim, stats)


# --------------------------------------------------------------------------------------
# .vtp
# --------------------------------------------------------------------------------------


def test_vtp_round_trip_and_structure(tmp_path):
    rng = np.random.default_rng(1)
    n = 57
    x = rng.standard_normal((n, 3))
    v = rng.standard_normal((n, 3))
    rho = 1000 + rng.random(n)
    path = write_polydata(tmp_path / "a.vtp", x, {"velocity": v, "density": rho}, time=0.25)

    points, data, (conn, offsets) = read_polydata(path, with_verts=True)
    np.testing.assert_array_equal(points, x)  # points are Float64: exact
    assert data["velocity"].shape == (n, 3) and data["density"].shape == (n,)
    np.testing.assert_array_equal(data["velocity"], v.astype(np.float32))
    np.testing.assert_array_equal(data["density"], rho.astype(np.float32))
    np.testing.assert_array_equal(conn, np.arange(n))
    np.testing.assert_array_equal(offsets, np.arange(1, n + 1))

    root = ET.parse(path).getroot()  # well-formed XML
    assert root.tag == "VTKFile" and root.get("type") == "PolyData"
    assert root.get("header_type") == "UInt64" and root.get("byte_order") == "LittleEndian"
    piece = root.find("PolyData/Piece")
    assert piece.get("NumberOfPoints") == str(n) and piece.get("NumberOfVerts") == str(n)
    assert piece.find("Verts") is not None
    assert piece.find("Points/DataArray").get("type") == "Float64"
    for arr in piece.iter("DataArray"):
        assert arr.get("format") == "binary"
    # header = UInt64 byte count of the data that follows it
    dens = piece.find("PointData/DataArray[@Name='density']")
    assert dens.get("type") == "Float32"
    raw = base64.b64decode(dens.text)
    assert int(np.frombuffer(raw[:8], "<u8")[0]) == 4 * n == len(raw) - 8
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed away


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_vtp_tiny(tmp_path, n):
    x = np.arange(3 * n, dtype=float).reshape(n, 3)
    write_polydata(tmp_path / "t.vtp", x, {"density": np.ones(n), "id": np.arange(n)})
    points, data = read_polydata(tmp_path / "t.vtp")
    assert points.shape == (n, 3)
    np.testing.assert_array_equal(points, x)
    np.testing.assert_array_equal(data["id"], np.arange(n))


def test_vtp_rejects_bad_shapes(tmp_path):
    with pytest.raises(ValueError, match="points"):
        write_polydata(tmp_path / "b.vtp", np.zeros((4, 2)), {})
    with pytest.raises(ValueError, match="density"):
        write_polydata(tmp_path / "b.vtp", np.zeros((4, 3)), {"density": np.zeros(5)})
    assert not (tmp_path / "b.vtp").exists()


def test_pvd_valid_and_ordered(tmp_path):
    entries = [(0.0, "frames/frame_00000.vtp"), (0.04, "frames/frame_00001.vtp"),
               (0.08, "frames/frame_00002.vtp")]
    write_pvd(tmp_path / "series.pvd", entries)
    root = ET.parse(tmp_path / "series.pvd").getroot()
    assert root.get("type") == "Collection"
    assert [d.get("file") for d in root.find("Collection")] == [f for _, f in entries]
    assert read_pvd(tmp_path / "series.pvd") == entries


# --------------------------------------------------------------------------------------
# FrameWriter
# --------------------------------------------------------------------------------------


def test_frame_writer_uneven_dt(tmp_path):
    interval = 0.01
    rng = np.random.default_rng(2)
    dts = list(rng.uniform(0.05, 0.45, size=400) * interval)  # always < interval / 2
    sim = FakeSim()
    fw = FrameWriter(tmp_path, interval, ["velocity", "density"])
    fw.start(sim)
    advance(sim, dts, [fw])

    expected = 1 + int(np.floor(sim.time / interval + 1e-9))  # frame 0 + each output time
    assert len(fw.frames) == expected
    files = sorted((tmp_path / "frames").glob("frame_*.vtp"))
    assert [f.name for f in files] == [f"frame_{i:05d}.vtp" for i in range(expected)]
    # each frame is the first step at or past its output time
    times = [t for t, _ in fw.frames]
    assert times[0] == 0.0
    for k, t in enumerate(times[1:], start=1):
        assert k * interval <= t < k * interval + 0.45 * interval + 1e-12

    series = read_pvd(tmp_path / "series.pvd")
    assert series == fw.frames
    assert all((tmp_path / f).is_file() for _, f in series)
    assert [t for t, _ in series] == sorted(t for t, _ in series)

    bx, _ = read_polydata(tmp_path / "boundary.vtp")
    np.testing.assert_array_equal(bx, sim.boundary.x)
    x_last, d_last = read_polydata(tmp_path / files[-1].relative_to(tmp_path))
    assert set(d_last) == {"velocity", "density"} and x_last.shape == (20, 3)


def test_frame_writer_round_off_and_big_steps(tmp_path):
    # dt = interval / 3: after 3 steps sim.time is 0.1 only up to round-off
    sim = FakeSim()
    fw = FrameWriter(tmp_path / "a", 0.1, [])
    fw.start(sim)
    advance(sim, [0.1 / 3] * 30, [fw])
    assert len(fw.frames) == 11
    steps = [s.step for s in sim.stats if any(abs(s.t - t) < 1e-15 for t, _ in fw.frames)]
    assert steps == list(range(3, 31, 3))  # written on time, never one step late

    # steps larger than the interval: one frame per step, missed output times skipped
    sim = FakeSim()
    fw = FrameWriter(tmp_path / "b", 0.01, ["pressure"])
    fw.start(sim)
    advance(sim, [0.025] * 4, [fw])
    assert [round(t, 12) for t, _ in fw.frames] == [0.0, 0.025, 0.05, 0.075, 0.1]


def test_frame_writer_removes_stale_frames(tmp_path):
    for _ in range(2):
        sim = FakeSim()
        fw = FrameWriter(tmp_path, 0.01, [])
        fw.start(sim)
        advance(sim, [0.01] * (5 if _ == 0 else 2), [fw])
    assert len(list((tmp_path / "frames").glob("frame_*.vtp"))) == 3 == len(fw.frames)


# --------------------------------------------------------------------------------------
# StatsWriter, config.json
# --------------------------------------------------------------------------------------


def test_stats_writer_rows_and_flush(tmp_path):
    sim = FakeSim()
    path = tmp_path / "stats.csv"
    sw = StatsWriter(path)
    advance(sim, [1e-3] * 17, [sw])
    # still open: every row must already be on disk
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 17 == sw.rows
    assert list(rows[0]) == list(sim.stats[0].to_row())
    assert [int(r["step"]) for r in rows] == list(range(1, 18))
    assert float(rows[-1]["t"]) == pytest.approx(sim.time, rel=1e-15)
    sw.close()
    sw.close()


def test_write_config(tmp_path):
    class FakeScene:
        def model_dump(self, mode="python"):
            assert mode == "json"
            return {"name": "fake", "time": {"end": 1.0}}

    path = write_config(tmp_path / "out", FakeScene(), run={"until": 0.5})
    doc = json.loads(path.read_text())
    assert doc["scene"] == {"name": "fake", "time": {"end": 1.0}}
    assert doc["run"] == {"until": 0.5}
    assert isinstance(doc["rheosph_version"], str) and doc["rheosph_version"]
