"""Particle loops that share their rows out while they run, not in fixed halves.

Numba's ``prange`` on its OpenMP layer gives each thread one fixed share of the iterations
(libgomp's static schedule; ``numba.set_parallel_chunksize`` only cuts the shares into
pieces that are still handed out statically). When one core runs slower than the other
(another process on it, or, on a shared virtual machine, a virtual core that the host
serves less: on this project's machine the same busy loop took 0.12 s on one core and
0.33-0.37 s on the other for minutes at a time, measured with ``taskset``), every loop
waits for the slow core's half, and two threads ran barely faster than one.

The hot kernels therefore loop as::

    counter = np.zeros(1, dtype=np.int64)
    for t in prange(chunks(n)):                  # slots, shared out statically
        first, end = next_rows(counter, n)       # an atomic fetch-and-add
        while first < end:
            for i in range(first, end):
                ...                              # the row, as before
            first, end = next_rows(counter, n)

so a thread takes the next ``CHUNK`` rows whenever it is done with its last ones: each
thread's first slot takes chunks until none is left, and the thread's other slots then
find none (one atomic operation each). The slots are as many as the chunks, so any thread
count up to that takes part, and the kernel needs no thread count (``numba.get_num_threads``
inside a kernel keeps it out of the disk cache). Each row
is still computed by one thread in its fixed order, so no result depends on which thread
computes it or on the thread count (``tests/test_threads.py``). On the paper's column,
with the two cores at unequal speeds, D v took 0.52-0.54 ms a call this way against 0.62 ms
in fixed halves and 0.82 ms on one thread (one process, medians of 100 calls, interleaved).
"""

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

from ._numba import DEVICE

#: rows a thread takes at a time (about 20 a thread per loop on the paper's column)
CHUNK = 256


@intrinsic
def _fetch_add(typingctx, counter, increment):
    """counter[0] += increment atomically; returns the value before (int64)."""
    sig = types.int64(counter, increment)

    def codegen(context, builder, signature, args):
        arr, inc = args
        data = context.make_array(signature.args[0])(context, builder, arr).data
        return builder.atomic_rmw("add", data, inc, "monotonic")

    return sig, codegen


@njit(**DEVICE)
def next_rows(counter, n):
    """(first, end) of the next ``CHUNK`` rows of n to compute, first >= end when none is
    left (``counter``: a fresh int64 array of one element, shared by the loop's threads)."""
    first = _fetch_add(counter, np.int64(1)) * CHUNK
    return first, min(first + CHUNK, n)


@njit(**DEVICE)
def chunks(n):
    """The number of chunks of ``CHUNK`` rows in n rows."""
    return (n + CHUNK - 1) // CHUNK
