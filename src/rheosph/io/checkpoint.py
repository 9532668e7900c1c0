"""Checkpoints of a run: ``OUT/checkpoints/checkpoint_<step>.npz``, written atomically.

Format (version 1): an uncompressed NumPy ``.npz`` archive (a zip file; every member has a
CRC-32, so a truncated or damaged file fails to load instead of loading wrong numbers):

- one member per array of :meth:`rheosph.simulation.Simulation.checkpoint_state`, under its
  flat key (``particles/x``, ``particles/v``, ``particles/rho``, ``particles/p``,
  ``particles/mu``, ``particles/gamma_dot``, ``boundary/p``, ``search/verlet_start``,
  ``search/verlet_idx``, ``search/x_ref``, ``search/x_prev``, ``search/pairs``,
  ``pressure/pi_wall``, ``pressure/warm``, ``pressure/active``, ``pressure/counters``,
  ``stepper/sorted_at``, ``sim/clock`` = [time, dt] [s], ``sim/counters`` = [steps,
  unconverged pressure steps, unconverged viscosity steps], ``sim/boundary_sha256``), in SI
  units, float64 unless the solver keeps another type;
- ``meta``: UTF-8 JSON as a uint8 array, ``{"format": "rheosph-checkpoint",
  "format_version": 1, "rheosph_version", "created_utc", "time", "step", "dt",
  "numba_threads", "scene" (the resolved scene the run uses), "scene_requested" (the scene
  as asked for, before any ``--retry-smaller-dt``), "retries", "outputs" (what the output
  files held when it was written: frames, stats rows, probe rows, their schedules),
  "schedule" (the next checkpoint time)}``.

A file is written to ``.checkpoint_<step>.npz.XXXX.tmp`` in the same folder, fsynced and
renamed (:mod:`rheosph.io.atomic`), then all but the newest ``keep`` checkpoints are
deleted: a crash at any moment leaves the previous checkpoints intact.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import time
import zipfile
from pathlib import Path

import numpy as np

from rheosph.errors import CheckpointError
from rheosph.io.atomic import atomic_file, remove_stale_temporaries
from rheosph.io.writer import skip_reached

__all__ = ["CheckpointWriter", "write_checkpoint", "read_checkpoint", "list_checkpoints",
           "latest_checkpoint", "FORMAT", "FORMAT_VERSION"]

FORMAT = "rheosph-checkpoint"
FORMAT_VERSION = 1
_NAME = "checkpoint_{step:09d}.npz"
_NAME_RE = re.compile(r"checkpoint_(\d+)\.npz")


def write_checkpoint(folder: str | os.PathLike, arrays: dict, meta: dict, step: int) -> Path:
    """Write one checkpoint file atomically into ``folder`` (created); returns its path.

    Parameters
    ----------
    arrays : dict of str -> numpy.ndarray
        The state (``Simulation.checkpoint_state()``).
    meta : dict
        JSON-serialisable description (see the module docstring); ``format`` and
        ``format_version`` are added.
    step : int
        Steps taken, for the file name.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    doc = {"format": FORMAT, "format_version": FORMAT_VERSION, **meta}
    members = {k: np.asarray(v) for k, v in arrays.items()}
    members["meta"] = np.frombuffer(json.dumps(doc).encode("utf-8"), dtype=np.uint8)
    path = folder / _NAME.format(step=int(step))
    with atomic_file(path) as f:
        np.savez(f, **members)
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict, dict]:
    """Read a checkpoint; returns ``(arrays, meta)``.

    Every member is read in full, so its CRC is checked. Raises
    :class:`rheosph.errors.CheckpointError` naming the file and the problem (truncated,
    damaged, not a rheosph checkpoint, a newer format).
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    try:
        meta = json.loads(bytes(arrays.pop("meta")).decode("utf-8"))
    except (KeyError, ValueError) as exc:
        raise CheckpointError(f"{path}: no valid meta record ({exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a rheosph checkpoint")
    if int(meta.get("format_version", 0)) > FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format {meta.get('format_version')} is newer than this "
                              f"rheosph reads ({FORMAT_VERSION}); use rheosph {meta.get('rheosph_version')}")
    return arrays, meta


def list_checkpoints(folder: str | os.PathLike) -> list[Path]:
    """The checkpoint files in ``folder``, oldest first (by step)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := _NAME_RE.fullmatch(p.name))]
    return [p for _, p in sorted(found)]


def latest_checkpoint(folder: str | os.PathLike):
    """The newest checkpoint of ``folder`` that reads back.

    Returns ``(path, arrays, meta, skipped)`` with ``skipped`` a list of ``(path, reason)``
    for the newer files that did not read (warn about them), or ``(None, None, None,
    skipped)`` when none reads.
    """
    skipped = []
    for path in reversed(list_checkpoints(folder)):
        try:
            arrays, meta = read_checkpoint(path)
        except CheckpointError as exc:
            skipped.append((path, str(exc)))
            continue
        return path, arrays, meta, skipped
    return None, None, None, skipped


class CheckpointWriter:
    """Callback that writes checkpoints every ``interval`` simulated seconds and/or every
    ``every`` wall-clock seconds, keeping the newest ``keep``.

    Parameters
    ----------
    folder : path-like
        ``OUT/checkpoints``.
    interval : float
        Simulated time between checkpoints [s], from the start time ``t0`` (multiples of it, as
        frames are); 0: none by simulated time.
    every : float
        Wall-clock time between checkpoints [s]; 0: none by wall time.
    keep : int
        Checkpoints kept (>= 1).
    meta : callable
        ``meta() -> dict``: the JSON part of each checkpoint (scene, outputs, ...).
    t0 : float
        Start of the simulated-time schedule [s].
    next_index : int
        Index k of the next checkpoint time t0 + k interval (a resumed run passes the
        saved one).

    Attributes
    ----------
    last : tuple (path, time [s], step) or None
        The newest checkpoint written or taken over (:meth:`adopt`).
    """

    def __init__(self, folder, interval: float, every: float, keep: int, meta, t0: float = 0.0,
                 next_index: int = 1):
        self.folder = Path(folder)
        self.interval = float(interval)
        self.every = float(every)
        self.keep = max(1, int(keep))
        self._meta = meta
        self._t0 = float(t0)
        self._k = int(next_index)
        self._wall = time.monotonic()
        self.last = None
        self.folder.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.folder)

    def adopt(self, path, t: float, step: int) -> None:
        """Take ``path`` (a checkpoint read at resume) as the newest one."""
        self.last = (Path(path), float(t), int(step))

    def schedule(self) -> dict:
        """The simulated-time schedule, for the meta record: ``{"t0", "next_index"}``."""
        return {"t0": self._t0, "next_index": self._k}

    def wants_fields(self, t: float) -> bool:
        """A checkpoint saves the fields as they are: it asks for none (see ``Simulation.run``)."""
        return False

    def _due(self, t: float) -> bool:
        by_time = self.interval > 0.0 and t >= self._t0 + self._k * self.interval - 1e-9 * self.interval
        return by_time or (self.every > 0.0 and time.monotonic() - self._wall >= self.every)

    def __call__(self, sim, stats=None) -> None:
        """After a step: write a checkpoint if one is due."""
        if self._due(float(sim.time)):
            self.write(sim)

    def write(self, sim) -> Path:
        """Write a checkpoint of ``sim`` now (once per step: a second call at the same step
        returns the first file)."""
        if self.last is not None and self.last[2] == sim.step_count and self.last[0].is_file():
            return self.last[0]
        t = float(sim.time)
        if self.interval > 0.0:  # skip every checkpoint time already reached
            self._k = skip_reached(self._t0, self.interval, self._k, t)
        meta = dict(self._meta())
        meta.update(
            created_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            time=t, step=int(sim.step_count), dt=float(sim.dt), schedule=self.schedule())
        path = write_checkpoint(self.folder, sim.checkpoint_state(), meta, sim.step_count)
        self._wall = time.monotonic()
        self.last = (path, t, int(sim.step_count))
        for old in list_checkpoints(self.folder)[:-self.keep]:
            old.unlink(missing_ok=True)
        return path
