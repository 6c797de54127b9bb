"""The runs of ``isocert simulate`` side by side in a pool of forked worker processes.

The runs of a cell (methods x gammas) are independent: each reads the same cell, run plan and
human track and writes only its own log. ``run_all`` computes ``one(setup, i, progress)`` for
every run index i, either in this process (``workers == 1``) or in ``workers`` processes
forked from it, and returns the results in run order, so a caller cannot tell which way they
were computed: the same floating-point operations run on the same inputs, and a result
crosses the process boundary by pickling, which keeps every float bit for bit
(``tests/test_simulate_pool.py`` compares results.json and the verdict of both ways).

- **Fork, not spawn**: a worker inherits the parent's loaded cell, plan, human track and
  compiled kernels (nothing is pickled on the way in but the run's index). The pool is
  forked before any PyBullet world connects (the parent opens none) and before a progress
  bar starts its thread (``isocert simulate`` draws its bar without one). Where fork is not
  available (not Linux or macOS), the runs execute in this process.
- **Progress**: a worker writes the steps it has done into a shared array (one integer per
  run, -1 until the run starts); the parent polls it and calls ``on_progress`` from its own
  thread, so a bar can show every run in flight and each completion.
- **Errors**: an ``IsocertError`` raised in a worker is re-raised here as the same error
  (the project's errors pickle with their parts); a worker that dies (killed, crashed) is a
  ``ModelError`` naming the run, never a traceback of the pool.
- **Ctrl-C**: the workers take SIGINT's default action (they end at once and print
  nothing); the parent stops the pool, ends any worker still running and re-raises
  KeyboardInterrupt, so the command's staged output is never begun.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Generic, TypeVar

from isocert.errors import ModelError, UsageError

S = TypeVar("S")
R = TypeVar("R")

#: on_progress(run index, steps done, steps in total), called from the calling thread.
ProgressFn = Callable[[int, int, int], None]
#: one(setup, run index, progress(k) or None) -> the run's result.
RunFn = Callable[[S, int, Callable[[int], None] | None], R]

#: How often the parent looks at the workers' progress, s.
POLL_S = 0.1


class _Job(Generic[S, R]):
    """What a forked worker reads: set in the parent just before the fork, inherited."""

    def __init__(self, setup: S, one: RunFn[S, R], slots: Any) -> None:
        self.setup, self.one, self.slots = setup, one, slots


_JOB: _Job[Any, Any] | None = None


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def resolve_workers(workers: int | None, runs: int) -> int:
    """The pool size: ``workers`` (None: auto = min(cores, runs)), never more than the runs,
    1 where fork is unavailable. Raises UsageError on workers < 1."""
    if workers is not None and workers < 1:
        raise UsageError("--workers", f"a whole number >= 1 (1: in this process), got {workers}")
    n = available_cores() if workers is None else workers
    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return max(1, min(n, runs))


def run_all(
    setup: S,
    count: int,
    one: RunFn[S, R],
    *,
    workers: int,
    total_steps: int,
    on_progress: ProgressFn | None = None,
    labels: Sequence[str] = (),
) -> list[R]:
    """``[one(setup, i, progress) for i in range(count)]``, on ``workers`` processes.

    ``total_steps`` is what ``on_progress`` reports as each run's total (a run that ends
    early is reported complete when it ends); ``labels`` name the runs in errors."""
    if workers <= 1 or count <= 1:
        return [_in_process(setup, i, one, total_steps, on_progress) for i in range(count)]
    return _in_pool(setup, count, one, workers, total_steps, on_progress, labels)


def _in_process(
    setup: S, i: int, one: RunFn[S, R], total: int, on_progress: ProgressFn | None
) -> R:
    if on_progress is None:
        return one(setup, i, None)
    report = on_progress
    report(i, 0, total)
    result = one(setup, i, lambda k: report(i, k, total))
    report(i, total, total)
    return result


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: a worker ends at once, without a traceback.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _task(i: int) -> Any:
    job = _JOB
    if job is None:  # only a forked worker of run_all gets here
        raise ModelError("simulate: a pool worker started without its runs (not forked)")
    slots = job.slots
    slots[i] = 0

    def progress(k: int) -> None:
        slots[i] = k

    return job.one(job.setup, i, progress)


def _in_pool(
    setup: S,
    count: int,
    one: RunFn[S, R],
    workers: int,
    total: int,
    on_progress: ProgressFn | None,
    labels: Sequence[str],
) -> list[R]:
    global _JOB
    context = multiprocessing.get_context("fork")
    slots = context.Array("q", [-1] * count, lock=False)
    _JOB = _Job(setup, one, slots)
    results: dict[int, R] = {}
    shown = [-1] * count
    pool = ProcessPoolExecutor(
        max_workers=min(workers, count), mp_context=context, initializer=_worker_init
    )
    try:
        # With fork, the executor starts every worker at the first submit (before its own
        # management thread): the workers see _JOB as set above. gc.freeze: a worker's
        # garbage collector leaves the inherited objects alone, so their pages stay shared
        # (measured: a third of the workers' page faults, 46k -> 15k, on the paper cell).
        gc.freeze()
        try:
            futures: dict[Future[Any], int] = {pool.submit(_task, i): i for i in range(count)}
        finally:
            gc.unfreeze()
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=POLL_S, return_when=FIRST_COMPLETED)
            for f in done:
                i = futures[f]
                results[i] = _result(f, i, labels)
            if on_progress is not None:
                _report(slots, shown, results, total, on_progress)
    except BaseException:
        stop_pool(pool)
        raise
    finally:
        _JOB = None
    pool.shutdown(wait=True)
    return [results[i] for i in range(count)]


def _result(f: Future[Any], i: int, labels: Sequence[str]) -> Any:
    try:
        return f.result()
    except BrokenProcessPool:
        name = labels[i] if i < len(labels) else f"run {i + 1}"
        raise ModelError(
            f"simulate: a worker process ended without a result before run {name!r} finished "
            "(killed or crashed, e.g. out of memory); no result was written. Rerun with "
            "--workers 1 to run every run in this process"
        ) from None


def _report(
    slots: Any, shown: list[int], results: dict[int, Any], total: int, on_progress: ProgressFn
) -> None:
    """Tell ``on_progress`` what changed since the last poll, run by run, in order."""
    for i in range(len(shown)):
        k = total if i in results else int(slots[i])
        if k > shown[i]:
            if shown[i] < 0 and k > 0:
                on_progress(i, 0, total)  # a run is always seen to start
            shown[i] = k
            on_progress(i, k, total)


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the running workers now. Python's executor has
    no public way to end a running worker before 3.14, and ``shutdown`` drops its process
    table (``_processes``, in 3.11-3.14): the table is copied first, then each live worker
    is terminated and joined."""
    processes = dict(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes.values():
        if p.is_alive():
            p.terminate()
    for p in processes.values():
        p.join(timeout=5.0)
