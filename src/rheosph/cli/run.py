"""``rheosph run``: load a scene, run it, write the output folder; checkpoints and resume.

Thin on purpose: the physics is in :class:`rheosph.simulation.Simulation`; this
module wires the writers (:mod:`rheosph.io`), the checkpoints
(:mod:`rheosph.io.checkpoint`) and the progress bar to it as callbacks and turns failures
into messages and exit statuses.

Exit statuses: 0 done; 2 invalid scene or arguments, an output folder that holds another
run, no checkpoint to resume from (raised to :func:`rheosph.cli.main.main`); 3 simulation
failure (outputs and checkpoints kept); 4 outputs could not be written (disk full, no
permission; what was kept is listed); 75 stopped by SIGINT/SIGTERM after writing a
checkpoint (continue with ``--resume``); 130 stopped by a second signal without a
checkpoint. Every file is complete when written.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
from pathlib import Path

from rich.console import Console
from rich.text import Text

from rheosph.cli.progress import SETUP_NOTE, RunMonitor, first_step_note, make_progress
from rheosph.cli.signals import SignalGuard, Stopped
from rheosph.errors import CheckpointError, SimulationError, UsageError
from rheosph.io import FrameWriter, ProbeWriter, StatsWriter, probes_from_scene, write_config
from rheosph.io.atomic import remove_stale_temporaries
from rheosph.io.checkpoint import CheckpointWriter, latest_checkpoint, list_checkpoints
from rheosph.io.writer import frame_files, rheosph_version

__all__ = ["add_parser", "cmd_run", "slugify"]

EXIT_SIMULATION = 3
EXIT_OUTPUT = 4
EXIT_STOPPED = 75  # EX_TEMPFAIL: stopped with a checkpoint, try again (--resume)
EXIT_INTERRUPT = 130
#: --retry-smaller-dt halves the step at most this many times
MAX_RETRIES = 3
#: what marks a folder as holding a run
RUN_FILES = ("config.json", "stats.csv", "series.pvd", "boundary.vtp", "probes.csv")
#: scene keys a resumed run may change: when it ends, and how it checkpoints
RESUME_MAY_CHANGE = ("time.end", "output.checkpoint_interval", "output.keep_checkpoints")


def slugify(name: str) -> str:
    """Folder-safe form of a scene name: lower case, runs of other characters -> ``-``."""
    slug = re.sub(r"[^a-z0-9]+", "-", str(name).lower()).strip("-")
    return slug or "scene"


def _number_arg(text: str, what: str, positive: bool) -> float:
    """A finite float from ``text``, > 0 (``positive``) or >= 0, else an argparse error."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        raise argparse.ArgumentTypeError(f"must be a finite {what} {'>' if positive else '>='} 0, got {text}")
    return value


def _time_arg(text: str) -> float:
    """argparse type for ``--until``: a finite time > 0 [s]."""
    return _number_arg(text, "time [s]", True)


def _minutes_arg(text: str) -> float:
    """argparse type for ``--checkpoint-every``: finite minutes >= 0."""
    return _number_arg(text, "number of minutes", False)


def _steps_arg(text: str) -> int:
    """argparse type for ``--max-steps``: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def _threads_arg(text: str):
    """argparse type for ``--threads``: ``auto`` or a count from 1 to NUMBA_NUM_THREADS."""
    from rheosph.threads import parse_threads

    try:
        return parse_threads(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``run`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "run",
        help="run a scene and write frames, stats.csv and config.json",
        description="Run a scene. Output folder: frames/*.vtp + series.pvd (ParaView), "
        "boundary.vtp, stats.csv (one row per step), probes.csv (the scene's [[probe]] "
        "entries, one row per sample time), config.json (the resolved scene), "
        "checkpoints/*.npz (to continue with --resume). Exit status: 0 done, 2 bad input "
        "or refused, 3 simulation failed, 4 outputs could not be written, 75 stopped by "
        "SIGINT/SIGTERM after a checkpoint, 130 stopped by a second signal.",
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
        "--resume", action="store_true",
        help="continue the run in DIR from its newest readable checkpoint (same scene and --set "
        "options; time.end/--until may change); starts afresh if DIR holds no run")
    p.add_argument(
        "--overwrite", action="store_true",
        help="replace the run that DIR holds (without it, rheosph refuses to write into it)")
    p.add_argument(
        "--checkpoint-every", metavar="MINUTES", type=_minutes_arg, default=30.0,
        help="also checkpoint every MINUTES of wall time (default: %(default)g; 0: only every "
        "output.checkpoint_interval of simulated time, on a signal and at the end)")
    p.add_argument(
        "--retry-smaller-dt", action="store_true",
        help=f"when the simulation fails, restart from the last checkpoint with half the time "
        f"step (time.dt, dt_min, dt_max and cfl halved), at most {MAX_RETRIES} times")
    p.add_argument(
        "--max-steps", metavar="N", type=_steps_arg, default=None,
        help="stop after N steps (a smoke test; a checkpoint is written as at the end)")
    p.add_argument(
        "--threads", metavar="N", type=_threads_arg, default="auto",
        help="Numba threads of the steps: a count, or auto (default): the steps are timed on all "
        "threads and on one, and run on the faster, timed again every 30 s of wall time (one "
        "thread wins when another process keeps a core busy). The results do not depend on it")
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


def _cold_cache(scene) -> bool:
    """Whether the run compiles its kernels first (a fresh install; ``rheosph.warmup``)."""
    from rheosph import warmup

    return warmup.is_cold(warmup.profile_for(scene))


def _make_simulation(scene, threads="auto"):
    from rheosph.simulation import Simulation

    return Simulation(scene, threads=threads)


def _scene_source(text: str):
    """A path if ``text`` names a file (or ends in .toml), else a scene name: a built-in one
    (``default``) or one of the repository's ``scenes/`` (``paper/water-column-newtonian``)."""
    path = Path(text)
    if path.exists() or path.suffix == ".toml":
        return path
    return text


# --------------------------------------------------------------------------------------
# the output folder
# --------------------------------------------------------------------------------------


def describe_run(out_dir: Path) -> str | None:
    """What of a run ``out_dir`` holds ("config.json, 51 frames, 2 checkpoints"), None if nothing."""
    if not out_dir.is_dir():
        return None
    found = [name for name in RUN_FILES if (out_dir / name).exists()]
    frames = len(list((out_dir / "frames").glob("frame_*.vtp"))) if (out_dir / "frames").is_dir() else 0
    ckpts = len(list_checkpoints(out_dir / "checkpoints"))
    if frames:
        found.append(f"{frames} frame{'s' if frames != 1 else ''}")
    if ckpts:
        found.append(f"{ckpts} checkpoint{'s' if ckpts != 1 else ''}")
    return ", ".join(found) or None


def _clear_run(out_dir: Path) -> None:
    """Remove the files of an earlier run (only those rheosph writes) from ``out_dir``."""
    for name in RUN_FILES:
        (out_dir / name).unlink(missing_ok=True)
    for p in frame_files(out_dir / "frames"):
        p.unlink()
    for p in (out_dir / "checkpoints").glob("checkpoint_*.npz"):
        p.unlink()
    _remove_temporaries(out_dir)


def _remove_temporaries(out_dir: Path) -> None:
    """Remove the temporary files a killed run left half written in ``out_dir`` (frames,
    checkpoints, series.pvd, config.json): before a fresh start and before a resume."""
    for sub in ("frames", "checkpoints"):
        remove_stale_temporaries(out_dir / sub)
    remove_stale_temporaries(out_dir)


def _flat(d, prefix=""):
    """``{"time.end": 1.0, ...}`` of a nested dict (lists by index)."""
    out = {}
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else None
    if items is None:
        return {prefix: d}
    for k, v in items:
        out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _scene_differences(given: dict, saved: dict) -> list[str]:
    """Keys where two scene dumps differ (``path: saved -> given``), except RESUME_MAY_CHANGE."""
    a, b = _flat(saved), _flat(given)
    keys = sorted(set(a) | set(b))
    return [f"{k}: {a.get(k, '(unset)')!r} in the checkpoint, {b.get(k, '(unset)')!r} now" for k in keys
            if a.get(k) != b.get(k) and not any(k == m or k.startswith(m + ".") for m in RESUME_MAY_CHANGE)]


def _halved(scene_dump: dict) -> dict:
    """A scene dump with the time step halved: time.dt, dt_min, dt_max and cfl."""
    d = {**scene_dump, "time": dict(scene_dump["time"])}
    for key in ("dt", "dt_min", "dt_max", "cfl"):
        d["time"][key] = 0.5 * float(d["time"][key])
    return d


def _with_end(scene_dump: dict, requested) -> dict:
    """A checkpoint's scene dump with the end time and checkpoint settings of ``requested``."""
    d = {**scene_dump, "time": dict(scene_dump["time"]), "output": dict(scene_dump["output"])}
    d["time"]["end"] = float(requested.time.end)
    for key in ("checkpoint_interval", "keep_checkpoints"):
        d["output"][key] = getattr(requested.output, key)
    return d


def _scene_from_dump(d: dict):
    from rheosph.scene import load_scene

    return load_scene(d)


# --------------------------------------------------------------------------------------
# one attempt: set up (fresh, resumed or retried), run, report
# --------------------------------------------------------------------------------------


class _Run:
    """The state of one ``rheosph run`` across retries: the folder, the writers, messages."""

    def __init__(self, args, console: Console, err_console: Console, guard: SignalGuard):
        self.args = args
        self.console = console
        self.err = err_console
        self.guard = guard
        self.requested = _load_scene(_scene_source(args.scene), list(args.overrides))
        scene = self.requested
        self.out_dir = Path(args.out) if args.out is not None else Path("runs") / slugify(scene.name)
        self.t_end = float(args.until) if args.until is not None else float(scene.time.end)
        self.retries = 0
        self.sim = self.frames = self.stats = self.probes = self.ckpt = self.monitor = None

    # -- messages ---------------------------------------------------------------------

    def say(self, text: str, style: str = "yellow") -> None:
        self.err.print(Text(text, style=style), soft_wrap=True)

    def resume_command(self) -> str:
        parts = ["rheosph run", str(self.args.scene), "--out", str(self.out_dir), "--resume"]
        parts += [f"--set {o}" for o in self.args.overrides]
        if self.args.until is not None:
            parts.append(f"--until {self.args.until:g}")
        return " ".join(parts)

    def kept(self) -> str:
        """What the output folder holds now, for the failure messages."""
        bits = []
        if self.frames is not None:
            last = f", the last at t = {self.frames.frames[-1][0]:.6g} s" if self.frames.frames else ""
            bits.append(f"{len(self.frames.frames)} frames{last}")
        if self.stats is not None:
            bits.append(f"{self.stats.rows} rows in stats.csv")
        if self.probes is not None:
            bits.append(f"{self.probes.rows} in probes.csv")
        last = self.ckpt.last if self.ckpt is not None else None
        if last is not None:
            bits.append(f"checkpoint {last[0]} (t = {last[1]:.6g} s, step {last[2]})")
        else:
            bits.append("no checkpoint")
        return "; ".join(bits)

    # -- set-up -----------------------------------------------------------------------

    def open(self, mode: str) -> None:
        """Build the simulation and the writers: ``mode`` "fresh", "resume" or "retry" (from
        the newest checkpoint with the step halved; afresh with it when there is none)."""
        self.close()
        out = self.out_dir
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out {out}: exists and is not a folder")
        held = describe_run(out)
        found = latest_checkpoint(out / "checkpoints") if mode != "fresh" else (None, None, None, [])
        path, arrays, meta, skipped = found
        for bad, why in skipped:
            self.say(f"warning: skipping checkpoint {bad.name}: {why}")
        if mode == "fresh" and held and not self.args.overwrite:
            raise UsageError(f"{out} holds another run ({held}); pass --overwrite to replace it, or --resume "
                             f"to continue it")
        if mode == "resume" and path is None:
            if held:
                raise UsageError(f"{out} holds a run ({held}) but no readable checkpoint to resume from; "
                                 f"pass --overwrite instead of --resume to start it again")
            self.say(f"--resume: {out} holds no run yet, starting a new one", style="dim")
            mode = "fresh"
        if mode == "retry" and path is None:
            self.say("no checkpoint yet: the retry starts from t = 0")
        if path is None:
            base = self.requested.model_dump(mode="json")
            for _ in range(self.retries):
                base = _halved(base)
            scene = _scene_from_dump(base) if self.retries else self.requested
            out.mkdir(parents=True, exist_ok=True)
            _clear_run(out)
            self._build(scene, None, None, None)
            return
        if mode == "resume":
            diff = _scene_differences(self.requested.model_dump(mode="json"), meta.get("scene_requested", {}))
            if diff:
                raise UsageError(f"--resume: the scene differs from the one of {path} in\n  " + "\n  ".join(diff) +
                                 "\nresume with the same scene and --set options (see config.json), or start "
                                 "again with --overwrite")
            self.retries = int(meta.get("retries", 0))
        _remove_temporaries(self.out_dir)  # a frame the killed run was writing
        dump = _with_end(meta["scene"], self.requested)
        factor = 1.0
        if mode == "retry":  # the scene's step halved once per retry, whichever checkpoint this is
            saved = int(meta.get("retries", 0))
            for _ in range(self.retries - saved):
                dump = _halved(dump)
            factor = 0.5 ** (self.retries - saved)
        self._build(_scene_from_dump(dump), path, arrays, meta, dt_factor=factor)

    def _build(self, scene, path, arrays, meta, dt_factor: float = 1.0) -> None:
        out = self.out_dir
        self.scene = scene
        show = not self.args.quiet and self.console.is_terminal
        with self.console.status(SETUP_NOTE) if show and _cold_cache(scene) else contextlib.nullcontext():
            sim = _make_simulation(scene, getattr(self.args, "threads", "auto"))
        if path is not None:
            try:
                sim.restore_state(arrays, dt_factor=dt_factor)
            except (ValueError, KeyError) as exc:
                raise CheckpointError(f"{path}: does not fit the scene: {exc}") from None
            self._check_threads(meta)
        self.sim = sim
        write_config(out, scene, run={"source": str(self.args.scene), "overrides": list(self.args.overrides),
                                      "until": self.t_end, "resumed_from": str(path) if path else None,
                                      "retries": self.retries})
        outputs = meta["outputs"] if meta is not None else None
        frames = FrameWriter(out, scene.output.interval, scene.output.fields,
                             getattr(scene.output, "formats", ("vtp",)))
        stats = probes = None
        try:
            if outputs is None:
                frames.start(sim)
            else:
                frames.resume(sim, outputs["frames"])
            self.frames = frames
            self.surfaces = None
            if getattr(scene.output, "surface", False):
                from rheosph.surface import SurfaceWriter

                self.surfaces = SurfaceWriter(frames, 0.5 * scene.particles.spacing, scene.material.density,
                                              done=0 if outputs is None else None)
                self.surfaces(sim)  # frame 0 (a resume: nothing to do)
            stats = StatsWriter(out / "stats.csv", keep_rows=None if outputs is None else outputs["stats_rows"])
            self.stats = stats
            probes = self._probe_writer(scene, outputs)
            if probes is not None and outputs is None:
                probes.start(sim)
            self.probes = probes
        except ValueError as exc:  # the files do not hold what the checkpoint counted
            raise CheckpointError(f"{path}: the output files do not match it: {exc}") from None
        if hasattr(sim, "checkpoint_state"):
            sched = meta["schedule"] if meta is not None else {"t0": float(sim.time), "next_index": 1}
            self.ckpt = CheckpointWriter(out / "checkpoints", scene.output.checkpoint_interval,
                                         60.0 * self.args.checkpoint_every, scene.output.keep_checkpoints,
                                         self._meta, t0=sched["t0"], next_index=sched["next_index"])
            if path is not None:
                self.ckpt.adopt(path, float(sim.time), int(sim.step_count))

    def _probe_writer(self, scene, outputs) -> ProbeWriter | None:
        """The ``probes.csv`` writer of the scene's ``[[probe]]`` entries (sampled every
        ``output.interval`` unless a probe sets its own), or None without probes."""
        configs = list(getattr(scene, "probe", None) or [])
        path = self.out_dir / "probes.csv"
        if not configs:
            path.unlink(missing_ok=True)
            return None
        resume = outputs.get("probes") if outputs is not None else None
        return ProbeWriter(path, probes_from_scene(configs), scene.output.interval, resume=resume)

    def _check_threads(self, meta) -> None:
        import numba

        if meta.get("rheosph_version") != rheosph_version():
            self.say(f"warning: the checkpoint was written by rheosph {meta.get('rheosph_version')}, this is "
                     f"{rheosph_version()}: the continuation may differ from an uninterrupted run")
        # the pool size (it sets the blocks of the neighbour lists), not the threads of a step:
        # those change no result (rheosph.threads)
        saved, now = meta.get("numba_threads"), int(numba.config.NUMBA_NUM_THREADS)
        if saved is not None and int(saved) != now:
            self.say(f"warning: the checkpoint was written with {saved} Numba threads, this run has {now}: the "
                     "results will not be bit for bit those of an uninterrupted run (set NUMBA_NUM_THREADS)")

    def _meta(self) -> dict:
        import numba

        return {
            "rheosph_version": rheosph_version(),
            "numba_threads": int(numba.config.NUMBA_NUM_THREADS),
            "scene": self.scene.model_dump(mode="json"),
            "scene_requested": self.requested.model_dump(mode="json"),
            "retries": self.retries,
            "outputs": {"frames": self.frames.state(), "stats_rows": self.stats.rows,
                        "probes": self.probes.state() if self.probes is not None else None},
        }

    def close(self) -> None:
        for w in (self.stats, self.frames, self.probes):
            if w is not None:
                w.close()
        self.sim = self.frames = self.stats = self.probes = self.ckpt = None

    # -- the run ----------------------------------------------------------------------

    def loop(self) -> None:
        """Run to the end; exceptions (SimulationError, Stopped, OSError, ...) propagate."""
        sim = self.sim
        args = self.args
        progress = make_progress(self.console) if (not args.quiet and self.console.is_terminal) else None
        note = first_step_note(_cold_cache(self.scene))
        self.monitor = RunMonitor(int(sim.particles.n), float(sim.time), self.t_end, progress=progress,
                                  description=str(self.scene.name), note=note)
        # stats first: a row reaches stats.csv even if writing the frame then fails; the
        # checkpoint after the writers (it records what they wrote), the signal guard last
        callbacks = [self.stats, self.frames] + ([self.probes] if self.probes is not None else [])
        callbacks += [self.surfaces] if getattr(self, "surfaces", None) is not None else []
        callbacks += [self.monitor] + ([self.ckpt] if self.ckpt is not None else []) + [self.guard]
        kwargs = {"max_steps": args.max_steps} if args.max_steps is not None else {}
        self.guard()  # a signal during the set-up: stop before the first step
        if progress is None and not args.quiet:
            self.console.print(note, style="dim")
        if progress is not None:
            with progress:
                try:
                    sim.run(until=self.t_end, callbacks=callbacks, **kwargs)
                finally:
                    self.monitor.finish()
        else:
            sim.run(until=self.t_end, callbacks=callbacks, **kwargs)
        if self.ckpt is not None and (self.ckpt.interval > 0 or self.ckpt.every > 0):
            self.ckpt.write(sim)  # so that a later --resume --until T can extend the run

    def header(self) -> None:
        sim = self.sim
        boundary = getattr(sim, "boundary", None)
        n_boundary = int(len(boundary.x)) if boundary is not None else 0
        resumed = f" (resumed from step {sim.step_count})" if self.ckpt is not None and self.ckpt.last else ""
        self.console.print(
            Text.assemble(
                ("scene ", "dim"),
                (str(self.scene.name), "bold"),
                f": {int(sim.particles.n)} fluid + {n_boundary} boundary particles, "
                f"t = {float(sim.time):.4g} -> {self.t_end:.4g} s{resumed}, output -> {self.out_dir}",
            ),
            soft_wrap=True,
        )


def cmd_run(args: argparse.Namespace, console: Console, err_console: Console) -> int:
    """Execute ``rheosph run``; returns the exit status.

    :class:`rheosph.errors.SceneError`, :class:`~rheosph.errors.UsageError`,
    :class:`~rheosph.errors.CheckpointError` and unexpected exceptions propagate to
    ``main``, which formats them.
    """
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other: --resume continues the run in the "
                         "folder, --overwrite replaces it")
    with SignalGuard() as guard:
        run = _Run(args, console, err_console, guard)
        try:
            return _attempts(run)
        finally:
            run.close()


def _attempts(run: _Run) -> int:
    """Open and run, retrying with a smaller step after a failure when asked; the exit status."""
    mode = "resume" if run.args.resume else "fresh"
    while True:
        try:
            run.open(mode)
            if not run.args.quiet:
                run.header()
            run.loop()
        except SimulationError as exc:
            run.say(str(exc), style="bold red")
            if run.args.retry_smaller_dt and run.retries < MAX_RETRIES:
                run.retries += 1
                last = run.ckpt.last if run.ckpt is not None else None
                where = f"checkpoint {last[0].name} (t = {last[1]:.6g} s)" if last else "t = 0"
                run.say(f"--retry-smaller-dt: retry {run.retries} of {MAX_RETRIES} from {where} with the time "
                        f"step halved (time.dt, dt_min, dt_max and cfl x {0.5 ** run.retries:g} of the scene's)")
                mode = "retry"
                continue
            run.say(f"frames written so far are kept in {run.out_dir}: {run.kept()}", style="red")
            if run.args.retry_smaller_dt:
                run.say(f"gave up after {run.retries} retries with a smaller step", style="red")
            return EXIT_SIMULATION
        except Stopped as exc:
            return _stopped(run, exc.signame)
        except KeyboardInterrupt:
            sim = run.sim
            where = f" at t = {float(sim.time):.6g} s after {run.monitor.steps} steps" if sim is not None and \
                run.monitor is not None else ""
            run.say(f"interrupted{where}, without a new checkpoint; outputs kept in {run.out_dir}: {run.kept()}")
            return EXIT_INTERRUPT
        except OSError as exc:
            return _output_failed(run, exc)
        if not run.args.quiet and run.monitor is not None:
            run.console.print(run.monitor.summary(run.out_dir, title=f"{run.scene.name}: done"))
        return 0


def _stopped(run: _Run, signame: str) -> int:
    """After a SIGINT/SIGTERM: write the checkpoint (if the step was not checkpointed yet)."""
    sim = run.sim
    if sim is None or run.ckpt is None:
        run.say(f"stopped by {signame} before the run started; nothing to resume")
        return EXIT_INTERRUPT
    try:
        path = run.ckpt.write(sim)
    except OSError as exc:
        return _output_failed(run, exc)
    run.say(f"stopped by {signame} at t = {float(sim.time):.6g} s (step {sim.step_count}); checkpoint {path}\n"
            f"continue with: {run.resume_command()}")
    return EXIT_STOPPED


def _output_failed(run: _Run, exc: OSError) -> int:
    import errno

    what = "the disk is full" if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)) else \
        (exc.strerror or str(exc))
    where = f" ({exc.filename})" if exc.filename else ""
    run.say(f"cannot write the outputs{where}: {what}", style="bold red")
    run.say(f"kept in {run.out_dir}: {run.kept()} (every file listed is complete); free space, then continue "
            f"with: {run.resume_command()}", style="red")
    return EXIT_OUTPUT
