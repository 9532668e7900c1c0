"""SIGINT / SIGTERM during ``rheosph run``: finish the step, checkpoint, stop.

Slurm and Kubernetes send SIGTERM before they kill a job; Ctrl-C sends SIGINT. The first
signal only sets a flag (a message goes to stderr at once): the step under way finishes,
:class:`SignalGuard` as the last callback raises :class:`Stopped`, and the CLI writes a
checkpoint and exits with ``EXIT_STOPPED``. A second signal stops at once
(``KeyboardInterrupt``, exit 130, no checkpoint; the outputs written so far are complete).
"""

from __future__ import annotations

import os
import signal
import threading

__all__ = ["SignalGuard", "Stopped"]


class Stopped(Exception):
    """Raised after the step in which a SIGINT or SIGTERM arrived; ``signame`` says which."""

    def __init__(self, signame: str):
        self.signame = signame
        super().__init__(signame)


class SignalGuard:
    """Context manager that catches SIGINT and SIGTERM (main thread only; elsewhere it does
    nothing) and restores the previous handlers on exit; also a run callback that raises
    :class:`Stopped` once a signal has arrived.

    Attributes
    ----------
    received : str or None
        Name of the first signal caught ("SIGTERM"), None before.
    """

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self):
        self.received = None
        self._old = {}

    def __enter__(self) -> "SignalGuard":
        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                sig = getattr(signal, name, None)
                if sig is not None:
                    self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}

    def _handle(self, signum, frame) -> None:
        name = signal.Signals(signum).name
        if self.received is not None:
            raise KeyboardInterrupt(name)
        self.received = name
        # os.write, not print: a signal handler may interrupt a print to the same stream
        os.write(2, f"\n{name} received: finishing the current step, then writing a checkpoint "
                    f"(send it again to stop at once, without one)\n".encode())

    def wants_fields(self, t: float) -> bool:
        """The guard reads no field (see ``Simulation.run``)."""
        return False

    def __call__(self, sim=None, stats=None) -> None:
        """After a step: raise :class:`Stopped` if a signal arrived."""
        if self.received is not None:
            raise Stopped(self.received)
