"""Numba compilation options, defined once for the whole package.

``FASTMATH`` is the LLVM fast-math flag set {nsz, arcp, contract, afn, reassoc}.
It deliberately leaves out ``nnan`` and ``ninf``: ``fastmath=True`` would turn
those on and let LLVM delete the ``isnan``/``isinf`` checks that the failure
detection relies on.

Kernels never read tunable module globals (Numba freezes globals at compile
time); every tunable is an argument.
"""

FASTMATH = frozenset({"nsz", "arcp", "contract", "afn", "reassoc"})

#: options for serial device functions (inlined into the parallel drivers)
DEVICE = dict(cache=True, fastmath=set(FASTMATH), inline="always")
#: options for serial njit routines
SERIAL = dict(cache=True, fastmath=set(FASTMATH))
#: options for parallel drivers
PARALLEL = dict(cache=True, fastmath=set(FASTMATH), parallel=True)
