"""``rheosph run``: load a scene, run it, write the output folder.

Thin on purpose: the physics is in :class:`rheosph.simulation.Simulation`; this
module wires the writers (:mod:`rheosph.io`) and the progress bar to it as
callbacks and turns failures into messages and exit statuses.

Exit statuses: 0 done, 2 scene error (raised to :func:`rheosph.cli.main.main`),
3 simulation failure, 130 interrupted (Ctrl-C). Outputs written before a failure
or an interrupt are kept: every file is complete when written.
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

from rich.console import Console
from rich.text import Text

from rheosph.cli.progress import RunMonitor, make_progress
from rheosph.errors import SimulationError
from rheosph.io import FrameWriter, ProbeWriter, StatsWriter, probes_from_scene, write_config

__all__ = ["add_parser", "cmd_run", "slugify"]

EXIT_SIMULATION = 3
EXIT_INTERRUPT = 130


def slugify(name: str) -> str:
    """Folder-safe form of a scene name: lower case, runs of other characters -> ``-``."""
    slug = re.sub(r"[^a-z0-9]+", "-", str(name).lower()).strip("-")
    return slug or "scene"


def _time_arg(text: str) -> float:
    """argparse type for ``--until``: a finite time > 0 [s]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite time > 0 s, got {text}")
    return value


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``run`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "run",
        help="run a scene and write frames, stats.csv and config.json",
        description="Run a scene. Output folder: frames/*.vtp + series.pvd (ParaView), "
        "boundary.vtp, stats.csv (one row per step), probes.csv (the scene's [[probe]] "
        "entries, one row per sample time), config.json (the resolved scene).",
    )
    p.add_argument(
        "scene",
        nargs="?",
        default="default",
        metavar="SCENE",
        help="scene TOML file or built-in scene name (default: %(default)s; see `rheosph scenes`)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=None,
        help="output folder (default: runs/<scene name>)",
    )
    p.add_argument(
        "--until",
        metavar="T",
        type=_time_arg,
        default=None,
        help="stop at simulated time T [s] (default: the scene's time.end)",
    )
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        dest="overrides",
        action="append",
        default=[],
        help="override a scene setting, e.g. --set time.end=0.5 (repeatable)",
    )
    p.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar and no summary"
    )
    p.set_defaults(func=cmd_run)
    return p


# The solver is imported when a run starts, not when the CLI is imported, so that
# `rheosph --version` and `rheosph scenes` stay quick. Tests replace these two.
def _load_scene(source, overrides):
    from rheosph.scene import load_scene

    return load_scene(source, overrides=overrides)


def _make_simulation(scene):
    from rheosph.simulation import Simulation

    return Simulation(scene)


def _scene_source(text: str):
    """A path if ``text`` names a file (or ends in .toml), else a scene name: a built-in one
    (``default``) or one of the repository's ``scenes/`` (``paper/water-column-newtonian``)."""
    path = Path(text)
    if path.exists() or path.suffix == ".toml":
        return path
    return text


def _probe_writer(out_dir: Path, scene) -> ProbeWriter | None:
    """The ``probes.csv`` writer of the scene's ``[[probe]]`` entries (sampled every
    ``output.interval`` unless a probe sets its own), or None without probes; a
    ``probes.csv`` left by an earlier run into the folder is removed then, so the folder
    describes this run only."""
    configs = list(getattr(scene, "probe", None) or [])
    path = out_dir / "probes.csv"
    if not configs:
        path.unlink(missing_ok=True)
        return None
    return ProbeWriter(path, probes_from_scene(configs), scene.output.interval)


def cmd_run(args: argparse.Namespace, console: Console, err_console: Console) -> int:
    """Execute ``rheosph run``; returns the exit status.

    :class:`rheosph.errors.SceneError` and unexpected exceptions propagate to
    ``main``, which formats them.
    """
    scene = _load_scene(_scene_source(args.scene), list(args.overrides))
    out_dir = Path(args.out) if args.out is not None else Path("runs") / slugify(scene.name)
    out_dir.mkdir(parents=True, exist_ok=True)

    sim = _make_simulation(scene)
    t_end = float(args.until) if args.until is not None else float(scene.time.end)
    write_config(
        out_dir,
        scene,
        run={"source": str(args.scene), "overrides": list(args.overrides), "until": t_end},
    )

    n_fluid = int(sim.particles.n)
    boundary = getattr(sim, "boundary", None)
    n_boundary = int(len(boundary.x)) if boundary is not None else 0
    if not args.quiet:
        console.print(
            Text.assemble(
                ("scene ", "dim"),
                (str(scene.name), "bold"),
                f": {n_fluid} fluid + {n_boundary} boundary particles, "
                f"t = {float(sim.time):.4g} -> {t_end:.4g} s, output -> {out_dir}",
            ),
            soft_wrap=True,
        )

    frames = FrameWriter(out_dir, scene.output.interval, scene.output.fields)
    frames.start(sim)
    probe_writer = _probe_writer(out_dir, scene)
    if probe_writer is not None:
        try:
            probe_writer.start(sim)
        except BaseException:
            probe_writer.close()
            raise
    stats_writer = StatsWriter(out_dir / "stats.csv")
    # a live bar only on a terminal; a log file gets the header and the summary
    progress = make_progress(console) if (not args.quiet and console.is_terminal) else None
    monitor = RunMonitor(
        n_fluid, float(sim.time), t_end, progress=progress, description=str(scene.name)
    )
    # stats first: a row reaches stats.csv even if writing the frame then fails
    callbacks = [stats_writer, frames, monitor]
    if probe_writer is not None:
        callbacks.insert(2, probe_writer)
    try:
        if progress is not None:
            with progress:
                try:
                    sim.run(until=t_end, callbacks=callbacks)
                finally:
                    monitor.finish()
        else:
            sim.run(until=t_end, callbacks=callbacks)
    except SimulationError as exc:
        err_console.print(Text(str(exc), style="bold red"), soft_wrap=True)
        err_console.print(
            Text(
                f"frames written so far are kept in {out_dir} ({len(frames.frames)} frames, "
                f"{stats_writer.rows} rows in stats.csv"
                + (f", {probe_writer.rows} in probes.csv)" if probe_writer is not None else ")"),
                style="red",
            ),
            soft_wrap=True,
        )
        return EXIT_SIMULATION
    except KeyboardInterrupt:
        err_console.print(
            Text(
                f"interrupted at t = {float(sim.time):.6g} s after {monitor.steps} steps; "
                f"outputs kept in {out_dir}",
                style="yellow",
            ),
            soft_wrap=True,
        )
        return EXIT_INTERRUPT
    finally:
        stats_writer.close()
        frames.close()
        if probe_writer is not None:
            probe_writer.close()

    if not args.quiet:
        console.print(monitor.summary(out_dir, title=f"{scene.name}: done"))
    return 0
