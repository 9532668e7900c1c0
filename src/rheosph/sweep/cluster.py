"""Where a sweep runs: a ``LocalCluster`` sized to the machine, or an existing Dask cluster.

A local cluster has worker *processes* (a run holds the GIL in places, so threads would
serialise), one task slot each, and ``NUMBA_NUM_THREADS`` set in every worker's
environment: workers x Numba threads <= the cores this process may use, so the runs do not
oversubscribe the machine. The workers get no memory limit (a run's size is checked by
``rheosph run`` itself; Dask's limit would kill a large run, not slow it).

With ``--scheduler ADDRESS`` the sweep connects to a running scheduler (started by hand,
by dask-jobqueue on Slurm/PBS or by dask-kubernetes) and leaves it running; give those
workers one thread each (``--nthreads 1``) and a file system they share with the client,
where ``--out`` lies.

Dask is imported inside these functions only (the package imports without it).
"""

from __future__ import annotations

import contextlib
import logging

from rheosph.errors import UsageError
from rheosph.threads import usable_cores

__all__ = ["usable_cores", "local_size", "open_client"]

#: what pip installs for the sweeps
INSTALL_HINT = "pip install 'rheosph[sweep]'"


def local_size(workers: int | None, threads: int, jobs: int, cores: int | None = None) -> tuple[int, list[str]]:
    """The number of local workers, and warnings: ``workers`` if given, else as many as fit
    ``cores // threads``, never more than there are ``jobs`` (and at least one)."""
    cores = usable_cores() if cores is None else cores
    notes = []
    if workers is None:
        workers = max(1, cores // max(1, threads))
    elif workers * threads > cores:
        notes.append(f"warning: {workers} workers x {threads} Numba threads = {workers * threads} threads on "
                     f"{cores} cores: the runs will compete for them")
    return max(1, min(workers, max(1, jobs))), notes


def _require_distributed():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError(f"rheosph sweep needs dask.distributed: {INSTALL_HINT}") from None


@contextlib.contextmanager
def open_client(scheduler: str | None, workers: int, threads: int, dashboard_address: str | None = ":8787"):
    """A ``distributed.Client`` on a new local cluster, or on the scheduler at ``scheduler``.

    Yields ``(client, description)``; the local cluster is closed on exit, an external one
    is left running.
    """
    _require_distributed()
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise UsageError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        with client:
            info = client.scheduler_info()
            n = len(info.get("workers", {}))
            yield client, f"scheduler {scheduler} ({n} worker{'s' if n != 1 else ''} now)"
        return
    env = {"NUMBA_NUM_THREADS": str(threads), "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "OPENBLAS_NUM_THREADS": "1"}
    kwargs = dict(n_workers=workers, threads_per_worker=1, processes=True, memory_limit=0,
                  silence_logs=logging.ERROR, env=env)
    with contextlib.ExitStack() as stack:
        try:
            cluster = stack.enter_context(LocalCluster(dashboard_address=dashboard_address, **kwargs))
        except OSError as exc:  # the dashboard port: go on without a dashboard rather than stop
            logging.getLogger(__name__).debug("dashboard off: %s", exc)
            cluster = stack.enter_context(LocalCluster(dashboard_address=None, **kwargs))
        client = stack.enter_context(Client(cluster))
        yield client, f"local cluster: {workers} worker process{'es' if workers != 1 else ''} x {threads} " \
                      f"Numba thread{'s' if threads != 1 else ''}"


def dashboard(client, local: bool) -> str:
    """What to print for the dashboard: its address (with a note when a local scheduler lacks
    bokeh, so that the page only asks for it), or why there is none."""
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:
        services = {}
    if "dashboard" not in services:
        return "off"
    link = client.dashboard_link
    if local:
        import importlib.util

        if importlib.util.find_spec("bokeh") is None:
            return f"{link} (its pages need bokeh>=3.1: {INSTALL_HINT})"
    return link
