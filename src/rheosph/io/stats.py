"""``stats.csv``: one row per time step, written as the run goes.

The columns are the keys of the first ``StepStats.to_row()`` (step, t, dt, solver
iterations, density error, energy, per-phase timings...). They are not hard-coded
here, so a new column in ``StepStats`` shows up without touching this file.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

__all__ = ["StatsWriter"]


class StatsWriter:
    """Callback that appends ``stats.to_row()`` to a CSV file after every step.

    Each row goes to the file in one unbuffered write, so a crash or Ctrl-C never loses a
    step that was completed; when a write fails (a full disk) the partial row is cut off
    again, so the file always ends with a complete row. Use as
    ``sim.run(callbacks=[stats_writer])``, then :meth:`close` (or use it as a context
    manager).

    Parameters
    ----------
    path : path-like
        CSV file to create (truncated if it exists). Its folder is created.
    keep_rows : int, optional
        Reopen an existing file instead: keep its header and first ``keep_rows`` rows, drop
        the rest (rows a killed run wrote after its checkpoint) and append after them.

    Attributes
    ----------
    rows : int
        Number of data rows written so far.
    columns : list of str or None
        Header, taken from the first row; None before the first row.
    """

    def __init__(self, path: str | os.PathLike, keep_rows: int | None = None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns: list[str] | None = None
        self.rows = 0
        self._good = 0  # end of the last complete row [bytes]
        if keep_rows is not None:
            self._resume(int(keep_rows))
        else:
            self._file = open(self.path, "wb", buffering=0)

    def _resume(self, keep_rows: int) -> None:
        data = self.path.read_bytes() if self.path.is_file() or keep_rows else b""
        lines = data.split(b"\n")
        if len(lines) - 1 < keep_rows + (1 if keep_rows else 0):
            raise ValueError(f"{self.path} has fewer than the {keep_rows} rows the checkpoint counts")
        if keep_rows or lines[0]:
            self.columns = next(csv.reader([lines[0].decode("utf-8")]))
        self._good = sum(len(line) + 1 for line in lines[: 1 + keep_rows]) if self.columns else 0
        self._file = open(self.path, "r+b" if self.path.is_file() else "wb", buffering=0)
        self._file.truncate(self._good)
        self._file.seek(self._good)
        self.rows = keep_rows

    def wants_fields(self, t: float) -> bool:
        """The writer reads no particle field (see ``Simulation.run``)."""
        return False

    def __call__(self, sim, stats) -> None:
        """Write the row of ``stats`` (a ``StepStats``); ``sim`` is unused."""
        self.write_row(stats.to_row())

    def write_row(self, row: dict) -> None:
        """Write one row (a mapping column -> value) in one write.

        Raises
        ------
        ValueError
            If ``row`` has a column that the header does not (the file would be ambiguous).
        OSError
            When the write fails (the file is cut back to the last complete row first).
        """
        if self._file.closed:
            raise ValueError(f"{self.path} is closed")
        text = io.StringIO(newline="")
        writer = csv.DictWriter(text, fieldnames=self.columns or list(row.keys()), restval="",
                                extrasaction="raise", lineterminator="\n")
        if self.columns is None:
            writer.writeheader()
        writer.writerow(row)
        data = text.getvalue().encode("utf-8")
        try:
            done = 0
            while done < len(data):  # an unbuffered write may write less than asked
                done += self._file.write(data[done:])
        except OSError:
            try:  # a full disk: cut the partial row off, so the file ends with a complete row
                self._file.truncate(self._good)
                self._file.seek(self._good)
            except OSError:
                pass
            raise
        self.columns = writer.fieldnames
        self._good += len(data)
        self.rows += 1

    def close(self) -> None:
        """Close the file (idempotent)."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "StatsWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
