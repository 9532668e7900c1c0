"""Live progress bar and end-of-run summary for ``rheosph run`` (rich).

:class:`RunMonitor` is a ``callback(sim, stats)``: it keeps running totals for the
summary after every step and redraws the bar at most ``max_refresh_hz`` times per
second, so a fast run is not slowed by the terminal.
"""

from __future__ import annotations

import math
import time as _time

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

__all__ = ["RunMonitor", "make_progress"]


def make_progress(console: Console) -> Progress:
    """The run's progress bar: simulated time as the bar, then the live step figures.

    ``auto_refresh=False``: no drawing thread; :class:`RunMonitor` refreshes, throttled.
    """
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TaskProgressColumn(),
        TextColumn("{task.fields[t]}"),
        TextColumn("dt {task.fields[dt]}"),
        TextColumn("p-iter {task.fields[p_iter]}"),
        TextColumn("rho-err {task.fields[rho_err]}"),
        TextColumn("{task.fields[rate]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        auto_refresh=False,
        transient=False,
    )


#: shown in the bar until the first step is done, when Numba's cache has the kernels
FIRST_STEP_NOTE = "first step: loading the compiled kernels..."
#: the same on a fresh install: Numba compiles the kernels (once; cached in the package's
#: __pycache__ or NUMBA_CACHE_DIR), by one process per core while the run waits (rheosph.warmup)
COMPILING_NOTE = "compiling kernels (first run only, about half a minute)..."
#: shown while a cold-cache run sets its scene up (the set-up compiles kernels too)
SETUP_NOTE = "compiling kernels (first run only, about half a minute): setting up the scene..."


def first_step_note(cold: bool) -> str:
    """The note of the bar before the first step: ``COMPILING_NOTE`` on a cold cache."""
    return COMPILING_NOTE if cold else FIRST_STEP_NOTE


def _fmt_rate(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "-"


class RunMonitor:
    """Callback that feeds the progress bar and gathers the summary of a run.

    Parameters
    ----------
    n_particles : int
        Fluid particle count N (for particles/s = N * steps / wall seconds).
    t_start, t_end : float
        Simulated start and end time [s] (the bar goes from one to the other).
    progress : rich.progress.Progress, optional
        Bar to update; None for a quiet run (totals only).
    description : str
        Label left of the bar (the scene name).
    max_refresh_hz : float
        Upper bound on redraws per second.

    Attributes
    ----------
    steps : int
        Steps seen.
    t : float
        Simulated time after the last step [s].
    """

    def __init__(
        self,
        n_particles: int,
        t_start: float,
        t_end: float,
        progress: Progress | None = None,
        description: str = "run",
        max_refresh_hz: float = 10.0,
        note: str = FIRST_STEP_NOTE,
    ):
        self.n = int(n_particles)
        self.t_start = float(t_start)
        self.t_end = float(t_end)
        self.t = float(t_start)
        self.progress = progress
        self.min_gap = 1.0 / max_refresh_hz
        self.steps = 0
        self.pressure_iterations = 0
        self.density_error_max = 0.0
        self._wall0 = _time.perf_counter()
        self.first_step_s = math.nan  #: wall time of the first step [s]: Numba compiling or loading its cache
        self._last_draw = -math.inf
        self._task = None
        if progress is not None:
            self._task = progress.add_task(
                description,
                total=max(self.t_end - self.t_start, 0.0) or 1.0,
                t=f"{self.t_start:.4g}/{self.t_end:.4g} s",
                dt="-",
                p_iter="-",
                rho_err="-",
                rate=note,
            )
            progress.update(self._task, refresh=True)  # show the first-step note at once

    @property
    def wall_time(self) -> float:
        """Wall-clock seconds since the monitor was created."""
        return _time.perf_counter() - self._wall0

    def particle_rate(self) -> float:
        """Particle-steps per wall-clock second so far, the first step (warm-up) left out."""
        w = self.wall_time - self.first_step_s
        return self.n * (self.steps - 1) / w if self.steps > 1 and w > 0 else math.nan

    def wants_fields(self, t: float) -> bool:
        """The monitor reads no particle field (see ``Simulation.run``)."""
        return False

    def __call__(self, sim, stats) -> None:
        """After each step: add ``stats`` to the totals; redraw if the last redraw is old enough."""
        row = stats.to_row()
        self.steps += 1
        if self.steps == 1:
            self.first_step_s = self.wall_time
        self.t = float(sim.time)
        self.pressure_iterations += int(row.get("pressure_iterations", 0) or 0)
        err = float(row.get("density_error_max", 0.0) or 0.0)
        if err > self.density_error_max or math.isnan(err):
            self.density_error_max = err
        if self.progress is None:
            return
        now = _time.perf_counter()
        if now - self._last_draw < self.min_gap:
            return
        self._last_draw = now
        self._draw(row)

    def _draw(self, row: dict) -> None:
        self.progress.update(
            self._task,
            completed=min(max(self.t - self.t_start, 0.0), self.t_end - self.t_start),
            t=f"{self.t:.4g}/{self.t_end:.4g} s",
            dt=f"{float(row.get('dt', math.nan)):.2e} s",
            p_iter=f"{row.get('pressure_iterations', '-')}",
            rho_err=f"{100.0 * float(row.get('density_error_avg', math.nan)):.3f} %",
            rate=f"{_fmt_rate(self.particle_rate())} particles/s",
            refresh=True,
        )

    def finish(self, sim=None, stats=None) -> None:
        """Draw the final state of the bar (call before stopping the Progress)."""
        if self.progress is None:
            return
        if stats is not None:
            self._draw(stats.to_row())
        else:
            self.progress.update(
                self._task,
                completed=min(max(self.t - self.t_start, 0.0), self.t_end - self.t_start),
                t=f"{self.t:.4g}/{self.t_end:.4g} s",
                rate=f"{_fmt_rate(self.particle_rate())} particles/s",
                refresh=True,
            )

    def summary(self, out_dir, title: str = "run finished") -> Table:
        """A two-column table of the run's totals, for ``console.print``."""
        w = self.wall_time
        table = Table(title=title, show_header=False, box=None, title_justify="left")
        table.add_column(style="bold")
        table.add_column()
        table.add_row("steps", str(self.steps))
        table.add_row("simulated time", f"{self.t - self.t_start:.6g} s (t = {self.t:.6g} s)")
        table.add_row("wall time", f"{w:.3f} s")
        if self.steps:
            table.add_row("first step (warm-up)", f"{self.first_step_s:.3f} s (Numba compiling, or loading its cache)")
        if self.steps > 1:
            table.add_row("mean time per step", f"{1e3 * (w - self.first_step_s) / (self.steps - 1):.3f} ms "
                          "(after the first)")
            table.add_row("particle-steps/s", f"{_fmt_rate(self.particle_rate())} (N = {self.n})")
        if self.steps:
            table.add_row(
                "mean pressure iterations", f"{self.pressure_iterations / self.steps:.2f}"
            )
            table.add_row("max density error", f"{100.0 * self.density_error_max:.3f} %")
        table.add_row("output folder", str(out_dir))
        return table
