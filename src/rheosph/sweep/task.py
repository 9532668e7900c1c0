"""One case of a sweep, on a worker: ``rheosph run`` into the case's folder, then its metrics.

The run is the command line's own (:func:`rheosph.cli.main.dispatch` on the arguments of
``rheosph run``), with its checkpoints, resume, failure messages and exit statuses; its
output goes to ``CASE/run.log``. The case's status is kept in ``CASE/sweep_case.json``
(written atomically): ``running`` while it runs, then ``done`` or ``failed`` with the exit
status, the error message, the metrics, the wall time and the number of attempts. That
file is what a later sweep reads to skip, resume or retry the case.

Runs in a worker process of its own (processes, not threads: parts of a run hold the GIL),
one run per worker at a time; the Numba thread count of the run is set here
(``NUMBA_NUM_THREADS`` before Numba is imported, ``numba.set_num_threads`` in any case),
so that the runs of a machine do not oversubscribe its cores.
"""

from __future__ import annotations

import io
import json
import math
import os
import socket
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

__all__ = ["RECORD", "LOG", "TOPIC", "read_record", "write_record", "run_case", "first_error"]

#: the case's status file, in its folder
RECORD = "sweep_case.json"
#: the output of the case's `rheosph run` calls, in its folder
LOG = "run.log"
#: the dask event topic the workers announce a start on
TOPIC = "rheosph-sweep"


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def read_record(case_dir: str | os.PathLike) -> dict | None:
    """The status record of a case folder, None if it has none (or an unreadable one)."""
    try:
        return json.loads((Path(case_dir) / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def write_record(case_dir: str | os.PathLike, record: dict) -> None:
    """Write the status record atomically (never half a file, even on a kill)."""
    from rheosph.io.atomic import atomic_write_bytes

    atomic_write_bytes(Path(case_dir) / RECORD, (json.dumps(record, indent=2, allow_nan=True) + "\n").encode())


def _limit_threads(threads: int) -> int:
    """Give this run ``threads`` Numba threads (at most the pool size); returns the count.
    The sweep's cases already share out the cores, so a run here starts no second compiling
    process on a cold Numba cache (``rheosph.warmup``)."""
    os.environ["RHEOSPH_COMPILE_WORKER"] = "0"
    if "numba" not in sys.modules:
        os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba

    n = max(1, min(int(threads), int(numba.config.NUMBA_NUM_THREADS)))
    numba.set_num_threads(n)  # thread-local: this task's thread, where the run goes
    return n


def _announce(event: str, name: str) -> None:
    """Tell the sweep's client that the case started (a dask event; nothing off a worker)."""
    try:
        from distributed import get_worker

        get_worker().log_event(TOPIC, {"event": event, "case": name})
    except Exception:  # not on a dask worker (a direct call), or an old scheduler
        pass


class _Tee(io.TextIOBase):
    """A text stream that writes to several."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, s: str) -> int:
        for f in self.streams:
            f.write(s)
        return len(s)

    def flush(self) -> None:
        for f in self.streams:
            f.flush()


def first_error(stderr: str) -> str:
    """The error of a run from its stderr: the first line that is not a warning or a note,
    with the indented lines that follow it (the fields of a scene error), on one line."""
    lines = stderr.splitlines()
    for i, line in enumerate(lines):
        text = line.strip()
        if not text or text.startswith(("warning:", "--resume:", "no checkpoint yet", "run with RHEOSPH_DEBUG")):
            continue
        out = [text]
        for more in lines[i + 1:]:
            if more.startswith((" ", "\t")) and more.strip():
                out.append(more.strip())
            else:
                break
        return " ".join(out)
    return stderr.strip().replace("\n", " ")


def _rheosph_run(argv: list[str], log_path: Path) -> tuple[int, str]:
    """``rheosph run`` in this process with its output appended to ``log_path``; (exit
    status, what it wrote to stderr)."""
    from rich.console import Console

    from rheosph.cli.main import build_parser, dispatch

    err_text = io.StringIO()
    with open(log_path, "a", encoding="utf-8") as log:
        log.write(f"\n=== {_now()} on {socket.gethostname()} (pid {os.getpid()}): rheosph {' '.join(argv)}\n")
        log.flush()
        console = Console(file=log, width=120, highlight=False, soft_wrap=True)
        err_console = Console(file=_Tee(log, err_text), width=120, highlight=False, soft_wrap=True)
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # argparse wrote its message to sys.stderr
            return int(exc.code or 2), f"bad arguments for rheosph run: {' '.join(argv)}"
        code = dispatch(args, console, err_console)
        log.write(f"=== exit status {code}\n")
    return code, err_text.getvalue()


def run_case(job: dict[str, Any]) -> dict[str, Any]:
    """Run (or resume) one case and compute its metrics; returns its status record.

    Parameters
    ----------
    job : dict
        ``name`` (case), ``dir`` (its folder), ``scene``, ``overrides`` (``KEY=VALUE``
        strings: the sweep's ``set``, then the case's values), ``until`` [s] or None,
        ``action`` (``run``: resume from the newest checkpoint, or start afresh without
        one; ``retry``: start afresh; ``metrics``: only recompute the metrics of a done
        run), ``threads`` (Numba threads), ``checkpoint_every`` [min], ``metrics`` (a list of
        :class:`rheosph.sweep.metrics.Metric`).

    Returns
    -------
    dict
        The record also written to ``CASE/sweep_case.json``: ``case``, ``overrides``,
        ``status`` (done, failed, stopped), ``exit_code``, ``error``, ``metrics``,
        ``notes``, ``wall_time`` [s], ``attempts``, ``numba_threads``, ``host``, times.
    """
    from rheosph.io.checkpoint import list_checkpoints
    from rheosph.sweep.metrics import evaluate

    case_dir = Path(job["dir"])
    case_dir.mkdir(parents=True, exist_ok=True)
    before = read_record(case_dir) or {}
    record = {"case": job["name"], "overrides": list(job["overrides"]), "status": before.get("status"),
              "exit_code": before.get("exit_code"), "error": before.get("error", ""),
              "attempts": int(before.get("attempts", 0)), "wall_time": float(before.get("wall_time", 0.0)),
              "metrics": {}, "notes": [], "host": socket.gethostname()}
    if job["action"] != "metrics":
        threads = _limit_threads(job["threads"])
        checkpoints = list_checkpoints(case_dir / "checkpoints")
        fresh = job["action"] == "retry" or not checkpoints
        if fresh:  # nothing of an earlier attempt is kept
            record["wall_time"] = 0.0
        elif before.get("status") == "running" and before.get("started_epoch") is not None:
            # the last attempt was killed: its time up to the checkpoint this one resumes from counts
            kept = checkpoints[-1].stat().st_mtime - float(before["started_epoch"])
            record["wall_time"] += max(0.0, kept)
        record.update(status="running", exit_code=None, error="", attempts=record["attempts"] + 1,
                      numba_threads=threads, started_utc=_now(), started_epoch=time.time(), pid=os.getpid())
        write_record(case_dir, record)
        _announce("start", job["name"])
        # the sweep's thread budget, fixed: ``--threads auto`` would time the whole pool
        argv = ["run", str(job["scene"]), "--out", str(case_dir), "--checkpoint-every",
                repr(float(job["checkpoint_every"])), "--threads", str(threads)]
        for o in job["overrides"]:
            argv += ["--set", o]
        if job.get("until") is not None:
            argv += ["--until", repr(float(job["until"]))]
        argv.append("--overwrite" if fresh else "--resume")
        t0 = time.perf_counter()
        code, stderr = _rheosph_run(argv, case_dir / LOG)
        record["wall_time"] += time.perf_counter() - t0
        record["exit_code"] = code
        record["finished_utc"] = _now()
        if code == 0:
            record.update(status="done", error="")
        else:
            from rheosph.cli.run import EXIT_INTERRUPT, EXIT_STOPPED

            record["status"] = "stopped" if code in (EXIT_STOPPED, EXIT_INTERRUPT) else "failed"
            record["error"] = first_error(stderr) or f"rheosph run exited with status {code}"
    if record["status"] == "done":
        values, notes = evaluate(case_dir, job["metrics"], record)
        record["metrics"] = {k: (v if math.isfinite(v) else None) for k, v in values.items()}
        record["metric_specs"] = [m.text for m in job["metrics"]]
        record["notes"] = notes
    write_record(case_dir, record)
    return record
