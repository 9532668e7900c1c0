"""Numba compilation options, defined once for the whole package.

``FASTMATH`` is the LLVM fast-math flag set {nsz, arcp, contract, afn, reassoc}.
It deliberately leaves out ``nnan`` and ``ninf``: ``fastmath=True`` would turn
those on and let LLVM delete the ``isnan``/``isinf`` checks that the failure
detection relies on.

Kernels never read tunable module globals (Numba freezes globals at compile
time); every tunable is an argument.

Threads: Numba's OpenMP layer (the one it picks here) keeps its idle worker threads
spinning for a while after each parallel loop (libgomp's default, GOMP_SPINCOUNT 300,000,
then they sleep). A step runs a few dozen short parallel loops, so on an idle machine the
spin is what makes two threads faster than one: with OMP_WAIT_POLICY=PASSIVE (rheosph's
default before) each loop waited for a sleeping thread to wake, and two threads were slower
than one (docs/performance.md). When another process holds a core, the spinning threads
stall instead; ``rheosph.threads.ThreadTuner`` (``Simulation(threads="auto")``, the
default) then runs the steps on one thread. rheosph sets no OpenMP variable: the user's
OMP_WAIT_POLICY / GOMP_SPINCOUNT apply as they are.
"""

FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})

#: options for serial device functions (inlined into the parallel drivers)
DEVICE = dict(cache=True, fastmath=set(FASTMATH), inline="always")
#: device functions left to LLVM to inline or call: the neighbour search's cell scans.
#: Numba's own inlining of them into every variant of the search made the set-up of the
#: default scene compile in 23.5 s instead of 10.4 s on a fresh cache, and the search was
#: no faster (neighbour phase of the paper's column 4.5-4.6 ms a step either way, 1 thread)
CALLED = dict(cache=True, fastmath=set(FASTMATH))
#: options for serial njit routines
SERIAL = dict(cache=True, fastmath=set(FASTMATH))
#: options for parallel drivers
PARALLEL = dict(cache=True, fastmath=set(FASTMATH), parallel=True)
