"""Atomic file writes: a temporary file in the same folder, fsync, ``os.replace``.

A reader, a crash, a kill or a full disk never leaves a half-written file under the final
name: either the old file (or none) or the complete new one is there. The temporary file
(``.NAME.XXXX.tmp``) is removed when the write fails; one left by a killed process is
removed by :func:`remove_stale_temporaries`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_file", "atomic_write_bytes", "fsync_folder", "remove_stale_temporaries"]


def fsync_folder(folder: str | os.PathLike) -> None:
    """fsync a folder, so that a rename in it survives a power cut (a no-op where folders
    cannot be opened, e.g. on Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, fsync: bool = True):
    """Context manager yielding a binary file object; on a clean exit the data is flushed,
    fsynced (``fsync``) and renamed to ``path``; on an exception the temporary file is
    removed and the exception propagates (``path`` is untouched).

    Parameters
    ----------
    path : path-like
        Destination file. Its folder must exist.
    fsync : bool
        fsync the file and its folder (durable on a power cut), not only rename it.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an output file gets the usual mode
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            if fsync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        # KeyboardInterrupt and ENOSPC included: never leave the temporary file behind
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    if fsync:
        fsync_folder(path.parent)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, fsync: bool = True) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_file`)."""
    with atomic_file(path, fsync=fsync) as f:
        f.write(data)


def remove_stale_temporaries(folder: str | os.PathLike) -> list[Path]:
    """Delete the ``.NAME.XXXX.tmp`` files an interrupted :func:`atomic_file` left in
    ``folder``; returns what was removed."""
    folder = Path(folder)
    removed = []
    if folder.is_dir():
        for p in folder.glob(".*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed
