"""``rheosph warmup``: compile the kernels of every kind of scene now, on every core, so
that no later run waits for Numba (``rheosph.warmup``)."""

from __future__ import annotations

import argparse
import time

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

__all__ = ["add_parser", "cmd_warmup"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``warmup`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "warmup",
        help="compile the Numba kernels now (a fresh install compiles them at its first run)",
    )
    p.add_argument("--processes", type=int, default=None, metavar="N",
                   help="compiling processes (default: one per core)")
    p.set_defaults(func=cmd_warmup)
    return p


def cmd_warmup(args: argparse.Namespace, console: Console, err_console: Console) -> int:
    from rheosph import warmup
    from rheosph.errors import UsageError
    from rheosph.threads import usable_cores

    n = usable_cores() if args.processes is None else int(args.processes)
    if n < 1:
        raise UsageError(f"--processes must be at least 1, got {n}")
    t0 = time.perf_counter()
    with Progress(TextColumn("compiling kernels (first run only)"), BarColumn(), MofNCompleteColumn(),
                  TextColumn(f"on {n} process{'es' if n > 1 else ''}"), TimeElapsedColumn(),
                  console=err_console, transient=True, disable=not err_console.is_terminal) as bar:
        task = bar.add_task("compile", total=None)

        def step(done, total):
            bar.update(task, completed=done, total=total)

        total = warmup.compile_everything(n, progress=step)
    console.print(f"{total} kernels compiled or found in Numba's cache in {time.perf_counter() - t0:.1f} s")
    return 0
