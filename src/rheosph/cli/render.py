"""``rheosph render DIR``: PNG images and an MP4 of a run's frames (headless)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

__all__ = ["add_parser", "cmd_render"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("render", help="render a run's frames to PNG images and an MP4 (headless)")
    p.add_argument("run_dir", metavar="DIR", help="output folder of `rheosph run`")
    p.add_argument("--out", default=None, help="image folder (default DIR/render)")
    p.add_argument("--color", default="speed",
                   help="speed (default) or a point field: viscosity, pressure, density, shear_rate")
    p.add_argument("--no-mp4", action="store_true", help="images only")
    p.add_argument("--fps", type=int, default=8)
    p.set_defaults(func=cmd_render)
    return p


def cmd_render(args, console, err_console) -> int:
    from rich.text import Text

    from ..render import render_run

    run_dir = Path(args.run_dir)
    if not (run_dir / "series.pvd").is_file():
        err_console.print(Text(f"error: {run_dir} has no series.pvd (is it a `rheosph run` folder?)", style="red"))
        return 2
    with Progress(TextColumn("rendering"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=console, transient=True) as bar:
        task = bar.add_task("render", total=None)

        def tick(done, total):
            bar.update(task, completed=done, total=total)

        try:
            paths = render_run(run_dir, args.out, field=args.color, mp4=not args.no_mp4, fps=args.fps,
                               progress=tick)
        except ValueError as exc:
            err_console.print(Text(f"error: {exc}", style="red"))
            return 2
    console.print(f"{len(paths)} files written to {paths[0].parent}")
    return 0
