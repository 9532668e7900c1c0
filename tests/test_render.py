"""`rheosph render` draws PNG frames and an MP4 headless."""

import subprocess
import sys

import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("imageio_ffmpeg")


def test_render_a_short_run(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rheosph.cli.main"]
    r = subprocess.run(cmd + ["run", "--out", str(out), "--until", "0.08", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(cmd + ["render", str(out), "--color", "viscosity"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    pngs = sorted((out / "render").glob("frame_*.png"))
    assert len(pngs) == 3  # t = 0, 0.04, 0.08
    assert all(p.stat().st_size > 10_000 for p in pngs)
    assert pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    movie = out / "render" / "movie.mp4"
    assert movie.stat().st_size > 1000


def test_render_rejects_a_folder_without_frames(tmp_path):
    r = subprocess.run([sys.executable, "-m", "rheosph.cli.main", "render", str(tmp_path)], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "series.pvd" in r.stderr
