"""How many Numba threads the steps run on: a fixed count, or chosen by timing the steps.

A step runs a few dozen parallel loops of a millisecond or less. On an idle machine every
core helps; when another process holds a core, a thread that shares it stalls every loop,
and one thread is faster. No fixed setting is right on both (docs/performance.md, "Threads
when the machine is busy"), so by default (``threads = "auto"``) a :class:`ThreadTuner`
compares the last few steps on the current count with a few on the other (all of Numba's
threads, or one), runs on the faster, and compares again every ``interval`` seconds of
wall time, or sooner when the steps get markedly slower than at the last choice (the load
changed).

The thread count changes no result: every parallel loop of the step writes each particle's
value from one thread, in a fixed order, and the sums across particles are serial loops or
sums over fixed blocks added in block order (``rheosph.linalg``). ``tests/test_threads.py``
checks a run that switches every step against a one-thread run, bit for bit.
"""

from __future__ import annotations

import os
import statistics

import numba

__all__ = ["ThreadTuner", "available_threads", "parse_threads", "usable_cores"]


def usable_cores() -> int:
    """The number of cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


def available_threads() -> int:
    """Numba's thread pool: ``NUMBA_NUM_THREADS`` (by default the machine's cores)."""
    return max(1, int(numba.config.NUMBA_NUM_THREADS))


def parse_threads(value) -> int | str:
    """``"auto"`` or a thread count from 1 to ``available_threads()``; raises ValueError with
    the allowed range otherwise."""
    if isinstance(value, str) and value.strip().lower() == "auto":
        return "auto"
    try:
        n = int(value)
    except (TypeError, ValueError):
        n = 0
    if not 1 <= n <= available_threads() or str(value).strip() not in (str(n), f"{n}.0"):
        raise ValueError(f"threads must be 'auto' or a whole number from 1 to {available_threads()} "
                         f"(NUMBA_NUM_THREADS), got {value!r}")
    return n


class ThreadTuner:
    """Chooses, step by step, between all of Numba's threads and one.

    Call :meth:`before_step` before each step and :meth:`after_step` with its wall time.

    Parameters
    ----------
    threads : "auto" or int
        ``"auto"``: tune; a number: always that many threads.
    trial_steps : int
        Steps timed on each count per trial: the last ones on the current count, then as many
        on the other (after one step there that is not timed: the first on a new count).
    interval : float
        Wall seconds between trials [s]; at least 20 times the trial's own cost.
    slower : float
        A new trial starts early when the median of the last ``trial_steps`` steps exceeds
        this factor times the median the last choice was made on.
    skip : int
        Steps before the first trial (the first steps compile or load the kernels).
    """

    def __init__(self, threads="auto", trial_steps: int = 3, interval: float = 30.0, slower: float = 2.0,
                 skip: int = 2):
        self.mode = parse_threads(threads)
        self.most = available_threads()
        self.trial_steps = int(trial_steps)
        self.interval = float(interval)
        self.slower = float(slower)
        self._skip = int(skip)
        self.current = self.most if self.mode == "auto" else int(self.mode)
        self.choices = []  #: (step index, chosen count, {count: median step wall time [s]}) per trial
        self._plan = []  # (count, timed) of the trial's steps still to run
        self._trial = None  # during a trial: {count: step wall times [s]}
        self._recent = []  # wall times of the last steps on the current count
        self._chosen_time = None
        self._since = 0.0  # wall seconds since the last choice
        self._trial_cost = 0.0
        self._steps = 0
        self._timed = None

    @property
    def tuning(self) -> bool:
        """Whether the count is chosen by timing (``threads = "auto"`` with more than one thread)."""
        return self.mode == "auto" and self.most > 1

    def before_step(self) -> int:
        """Set Numba's thread count for the coming step; returns it."""
        self._timed = None
        if self.tuning and self._steps >= self._skip:
            if not self._plan and len(self._recent) == self.trial_steps and self._due():
                # the current count is timed by the steps just made; the other gets one step
                # that settles its threads, then as many timed steps
                other = 1 if self.current != 1 else self.most
                self._trial = {self.current: list(self._recent), other: []}
                self._plan = [(other, False)] + [(other, True)] * self.trial_steps
                self._trial_cost = 0.0
            if self._plan:
                self.current, timed = self._plan.pop(0)
                self._timed = self.current if timed else None
        numba.set_num_threads(self.current)
        return self.current

    def after_step(self, wall_time: float) -> None:
        """Record the wall time [s] of the step just made."""
        self._steps += 1
        if not self.tuning or self._steps <= self._skip:
            return
        if self._trial is not None:
            self._trial_cost += wall_time
            if self._timed is not None:
                self._trial[self._timed].append(wall_time)
            if not self._plan:
                self._choose()
            return
        self._since += wall_time
        self._recent = (self._recent + [wall_time])[-self.trial_steps:]

    def _due(self) -> bool:
        if self._chosen_time is None:
            return True
        if self._since >= max(self.interval, 20.0 * self._trial_cost):
            return True
        return statistics.median(self._recent) > self.slower * self._chosen_time

    def _choose(self) -> None:
        med = {n: statistics.median(t) for n, t in sorted(self._trial.items(), reverse=True)}
        best = min(med, key=med.get)
        self.current = best
        self._chosen_time = med[best]
        self.choices.append((self._steps, best, med))
        self._trial = None
        self._recent = []
        self._since = 0.0
