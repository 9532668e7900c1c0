"""``rheosph scenes``: list the built-in scenes and the repository's ``scenes/**/*.toml``.

Built-in scenes are the ``*.toml`` files shipped in ``rheosph.scene/builtin`` (found
with :mod:`importlib.resources`, so it works from a wheel too); they are run by name
(``rheosph run default``). Repository scenes are looked up under ``scenes/`` of the
current folder and of the source checkout rheosph is imported from, if any; they are
run by path.
"""

from __future__ import annotations

import argparse
import tomllib
from importlib import resources
from pathlib import Path

from rich.console import Console
from rich.table import Table

__all__ = ["add_parser", "cmd_scenes", "builtin_scenes", "repo_scenes"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``scenes`` on the CLI's subparsers."""
    p = subparsers.add_parser(
        "scenes",
        help="list built-in scenes (run by name) and the repository's scenes/ (run by path)",
    )
    p.set_defaults(func=cmd_scenes)
    return p


def _toml_name(read_text) -> str:
    """The scene's ``name`` key, or "" if the file does not parse or has none."""
    try:
        return str(tomllib.loads(read_text()).get("name", ""))
    except Exception:  # a broken file is still listed; `rheosph run` reports the error
        return ""


def builtin_scenes() -> list[tuple[str, str]]:
    """``(name, scene name inside the file)`` of every built-in scene, sorted by name."""
    try:
        folder = resources.files("rheosph.scene") / "builtin"
        entries = [e for e in folder.iterdir() if e.name.endswith(".toml") and e.is_file()]
    except (ModuleNotFoundError, FileNotFoundError, NotADirectoryError):
        return []
    return sorted((e.name[: -len(".toml")], _toml_name(e.read_text)) for e in entries)


def _repo_roots() -> list[Path]:
    roots = [Path.cwd()]
    # src/rheosph/cli/scenes.py -> the checkout root, when running from a source tree
    checkout = Path(__file__).resolve().parents[3]
    if (checkout / "pyproject.toml").is_file():
        roots.append(checkout)
    unique: list[Path] = []
    for r in roots:
        if r.resolve() not in [u.resolve() for u in unique]:
            unique.append(r)
    return unique


def repo_scenes() -> list[Path]:
    """Every ``scenes/**/*.toml`` under the current folder and the source checkout."""
    found: dict[Path, Path] = {}
    for root in _repo_roots():
        folder = root / "scenes"
        if folder.is_dir():
            for path in sorted(folder.rglob("*.toml")):
                found.setdefault(path.resolve(), path)
    return list(found.values())


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def cmd_scenes(args: argparse.Namespace, console: Console, err_console: Console) -> int:
    """Print the scene lists; returns 0."""
    builtins = builtin_scenes()
    if builtins:
        console.print("[bold]built-in scenes[/] (rheosph run NAME):")
        table = Table(box=None, show_header=False, padding=(0, 2))
        table.add_column(style="bold")
        table.add_column()
        for name, inner in builtins:
            table.add_row(name, inner)
        console.print(table)
    else:
        console.print("no built-in scenes found")
    files = repo_scenes()
    if files:
        console.print("[bold]repository scenes[/] (rheosph run PATH):")
        table = Table(box=None, show_header=False, padding=(0, 2))
        table.add_column(style="bold", overflow="fold")
        table.add_column()
        for path in files:
            table.add_row(_display(path), _toml_name(path.read_text))
        console.print(table)
    return 0
