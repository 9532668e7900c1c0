"""``stats.csv``: one row per time step, written as the run goes.

The columns are the keys of the first ``StepStats.to_row()`` (step, t, dt, solver
iterations, density error, energy, per-phase timings...). They are not hard-coded
here, so a new column in ``StepStats`` shows up without touching this file.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

__all__ = ["StatsWriter"]


class StatsWriter:
    """Callback that appends ``stats.to_row()`` to a CSV file after every step.

    The file is flushed after each row, so a crash or Ctrl-C never loses a step
    that was completed. Use as ``sim.run(callbacks=[stats_writer])``, then
    :meth:`close` (or use it as a context manager).

    Parameters
    ----------
    path : path-like
        CSV file to create (truncated if it exists). Its folder is created.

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
        self._writer: csv.DictWriter | None = None
        self.columns: list[str] | None = None
        self.rows = 0
        if keep_rows is not None:
            self._resume(int(keep_rows))
            return
        # newline="" as the csv module asks; line buffering is not enough for csv, flush by hand
        self._file = open(self.path, "w", newline="", encoding="utf-8")
        self._good = 0  # end of the last complete row [bytes]

    def _resume(self, keep_rows: int) -> None:
        """Keep the header and the first ``keep_rows`` rows of the existing file, drop the rest
        (rows a killed run wrote after its checkpoint), and append after them."""
        if not self.path.is_file() and keep_rows == 0:
            self.path.touch()
        with open(self.path, "r+", newline="", encoding="utf-8") as f:
            header = f.readline()
            end = f.tell()
            for _ in range(keep_rows):
                if not f.readline().endswith("\n"):
                    raise ValueError(f"{self.path} has fewer than the {keep_rows} rows the checkpoint counts")
                end = f.tell()
            f.truncate(end)
        self._file = open(self.path, "a", newline="", encoding="utf-8")
        self._good = end
        if header.strip():
            self.columns = next(csv.reader([header]))
            self._writer = csv.DictWriter(self._file, fieldnames=self.columns, restval="", extrasaction="raise")
        self.rows = keep_rows

    def wants_fields(self, t: float) -> bool:
        """The writer reads no particle field (see ``Simulation.run``)."""
        return False

    def __call__(self, sim, stats) -> None:
        """Write the row of ``stats`` (a ``StepStats``); ``sim`` is unused."""
        self.write_row(stats.to_row())

    def write_row(self, row: dict) -> None:
        """Write one row (a mapping column -> value) and flush.

        Raises
        ------
        ValueError
            If ``row`` has a column that the header does not (the file would be ambiguous).
        """
        if self._file.closed:
            raise ValueError(f"{self.path} is closed")
        try:
            if self._writer is None:
                self.columns = list(row.keys())
                self._writer = csv.DictWriter(
                    self._file, fieldnames=self.columns, restval="", extrasaction="raise"
                )
                self._writer.writeheader()
            self._writer.writerow(row)
            self._file.flush()
        except OSError:
            # a full disk: cut the partial row off, so the file ends with a complete row
            try:
                self._file.truncate(self._good)
            except (OSError, ValueError):
                pass
            raise
        self._good = self._file.tell()
        self.rows += 1

    def close(self) -> None:
        """Close the file (idempotent)."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "StatsWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
