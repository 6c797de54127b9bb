"""Process-level tuning for the long loops (simulate, stress workers, benchmarks)."""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

#: glibc mallopt parameters and the values set (bytes).
_M_TRIM_THRESHOLD, _M_TOP_PAD = -1, -2
TRIM_BYTES, PAD_BYTES = 128 << 20, 64 << 20
_TUNED: list[bool] = []


def tune_malloc() -> None:
    """Keep freed heap memory in the process instead of returning it to the kernel.

    Every control step allocates and frees small NumPy temporaries at the top of the heap;
    glibc's default trims the heap and the next step faults the pages back in: measured 40 %
    of a run's time in the kernel. A 64 MiB top pad removes it (the results do not change).
    It acts on the calling thread's arena: a thread started by another library (Dask runs
    tasks in worker threads) needs MALLOC_TOP_PAD_=67108864 in the environment before the
    process starts. Skipped where the C library has no mallopt (not glibc)."""
    if _TUNED:
        return
    _TUNED.append(True)
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(_M_TRIM_THRESHOLD, TRIM_BYTES)
    mallopt(_M_TOP_PAD, PAD_BYTES)


@contextmanager
def stderr_silenced() -> Iterator[None]:
    """File descriptor 2 goes to /dev/null inside the block (C libraries print there, e.g.
    pybullet's "pybullet build time" line on import). Python's sys.stderr is flushed first;
    where fd 2 cannot be redirected, nothing is silenced."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            try:
                yield
            finally:
                os.dup2(saved, 2)
    finally:
        os.close(saved)
