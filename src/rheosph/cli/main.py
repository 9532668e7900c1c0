"""The ``rheosph`` command: argument parsing, dispatch, and errors -> exit statuses.

Subcommands live in their own modules (:mod:`rheosph.cli.run`,
:mod:`rheosph.cli.scenes`, :mod:`rheosph.cli.render`, :mod:`rheosph.cli.sweep`,
:mod:`rheosph.cli.warmup`); each
registers itself with ``add_parser`` and returns an exit status.

Exit statuses
-------------
0
    success
1
    unexpected error: one-line message; ``RHEOSPH_DEBUG=1`` re-raises it for the traceback
2
    invalid scene or command line (:class:`rheosph.errors.SceneError`, argparse), a refused
    output folder or resume (:class:`~rheosph.errors.UsageError`), an unreadable checkpoint
    (:class:`~rheosph.errors.CheckpointError`), an unusable data file
    (:class:`~rheosph.errors.DataError`: a rheometer CSV, a run folder without frames)
3
    the simulation failed (:class:`rheosph.errors.SimulationError`); outputs kept. For
    ``rheosph sweep``: at least one of its runs failed (the others ran)
4
    the outputs could not be written (disk full, no permission); what was kept is listed
75
    stopped by SIGINT or SIGTERM after writing a checkpoint; continue with ``--resume`` (a
    sweep: run the same command again)
130
    stopped by a second signal (or Ctrl-C outside a run), without a checkpoint; outputs kept
"""

from __future__ import annotations

import argparse
import os
import sys

from rich.console import Console
from rich.text import Text

from rheosph.cli import run as _run
from rheosph.cli import scenes as _scenes
from rheosph.cli import surface as _surface
from rheosph.cli import export as _export
from rheosph.cli import render as _render
from rheosph.cli import rheology as _rheology
from rheosph.cli import sweep as _sweep
from rheosph.cli import warmup as _warmup
from rheosph.errors import CheckpointError, DataError, SceneError, SimulationError, UsageError
from rheosph.io.writer import rheosph_version

__all__ = ["main", "build_parser", "dispatch"]

EXIT_ERROR = 1
EXIT_USAGE = 2
DEBUG_ENV = "RHEOSPH_DEBUG"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="rheosph",
        description="Implicit SPH for non-Newtonian fluids.",
    )
    parser.add_argument(
        "--version", action="version", version=f"rheosph {rheosph_version()}"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _run.add_parser(sub)
    _scenes.add_parser(sub)
    _render.add_parser(sub)
    _export.add_parser(sub)
    _surface.add_parser(sub)
    _rheology.add_parser(sub)
    _sweep.add_parser(sub)
    _warmup.add_parser(sub)
    return parser


def _debug() -> bool:
    return os.environ.get(DEBUG_ENV, "").strip() not in ("", "0", "false", "no")


def main(argv: list[str] | None = None) -> int:
    """Run the CLI with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return EXIT_USAGE
    return dispatch(args, Console(), Console(stderr=True, highlight=False))


def dispatch(args: argparse.Namespace, console: Console, err_console: Console) -> int:
    """Run the subcommand of parsed ``args`` and turn its errors into messages on
    ``err_console`` and exit statuses (see the module docstring). ``rheosph sweep`` calls it
    on its workers with consoles that write to each run's ``run.log``."""
    try:
        return int(args.func(args, console, err_console))
    except (SceneError, UsageError, CheckpointError, DataError) as exc:
        err_console.print(Text(f"error: {exc}", style="red"), soft_wrap=True)
        return EXIT_USAGE
    except SimulationError as exc:  # raised outside a run loop (e.g. while building)
        err_console.print(Text(str(exc), style="bold red"), soft_wrap=True)
        return _run.EXIT_SIMULATION
    except KeyboardInterrupt:
        err_console.print(Text("interrupted", style="yellow"))
        return _run.EXIT_INTERRUPT
    except Exception as exc:
        if _debug():
            raise
        first = (str(exc).strip().splitlines() or [""])[0]
        msg = f"error: {type(exc).__name__}" + (f": {first}" if first else "")
        err_console.print(Text(msg, style="red"), soft_wrap=True)
        err_console.print(
            Text(f"run with {DEBUG_ENV}=1 for the traceback", style="dim"), soft_wrap=True
        )
        return EXIT_ERROR


if __name__ == "__main__":
    sys.exit(main())
