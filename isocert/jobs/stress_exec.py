"""Executors of the stress test (``isocert.jobs.stress``): a local process pool and Dask.

Both call ``fn(job)`` for every job in worker processes (the local pool spawns them, Dask's
LocalCluster forks them from a fork server) and return the outcomes in completion order (the
caller sorts them by sample index)."""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, TypeVar

from isocert.errors import ModelError
from isocert.sim.runtime import PAD_BYTES, TRIM_BYTES

J = TypeVar("J")
R = TypeVar("R")
ProgressFn = Callable[[int, int], None]


def run_local(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    workers: int,
    progress: ProgressFn | None,
    timeout_s: float | None,
) -> list[R]:
    """``fn`` over ``jobs`` in a pool of ``workers`` spawned processes."""
    # Spawned, not forked: the caller may hold threads (a Dask client, a progress bar).
    context = multiprocessing.get_context("spawn")
    out = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(fn, job) for job in jobs]
        try:
            for k, f in enumerate(as_completed(futures, timeout=timeout_s), start=1):
                out.append(f.result())
                if progress is not None:
                    progress(k, len(jobs))
        except TimeoutError:
            for f in futures:
                f.cancel()
            raise ModelError(
                f"stress: {len(jobs) - len(out)} of {len(jobs)} samples not done after "
                f"{timeout_s} s; raise the timeout or lower the samples"
            ) from None
    return out


#: Dask settings of the LocalCluster's workers. Measured per task (CPU seconds, 1 s horizon,
#: both gammas, 2 workers, 2026-12-16): 0.35-0.36 in the local pool, 0.52-0.56 in a default
#: Dask worker, 0.38-0.40 with these. The cause is Dask's statistical profiler: a thread that
#: samples every thread's stack each 10 ms, taking the GIL from the task thread. Dask's
#: default MALLOC_TRIM_THRESHOLD_ of 64 KiB contradicts ``runtime.tune_malloc``; setting it
#: as tune_malloc does halves the page faults per task (66 -> 38), too few to change the time.
#: Thread settings are not a cause: isocert sets OMP/OPENBLAS/MKL threads to 1 on import in
#: both executors. MALLOC_ARENA_MAX=1 was tried and is slower (page faults).
#: The worker's event loop wakes every 20 ms to time itself (``admin.tick``) and every
#: 0.5 s to sample host metrics for the dashboard (``admin.system-monitor``, with disk I/O):
#: each wake-up takes the GIL from the task thread. Measured (stress samples, 2 workers,
#: 3 rounds, 2026-12-16): the worker's CPU besides the task thread 0.006-0.012 s per sample
#: with the defaults, 0.003-0.0045 s with a 0.5 s tick and a 10 s monitor without disk I/O
#: (voluntary context switches per sample ~125 -> ~55). Neither is read by the memory limits
#: (they sample the process memory themselves) nor by anything isocert reports; a blocked
#: loop is still reported (``admin.tick.limit`` 3 s).
#: An external cluster needs the same: start its workers with
#: DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False, DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=
#: 500ms, DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL=10s, DASK_DISTRIBUTED__ADMIN__
#: SYSTEM_MONITOR__DISK=False, MALLOC_TRIM_THRESHOLD_=134217728 and MALLOC_TOP_PAD_=67108864
#: in their environment.
_LOOP_KEYS = (
    "distributed.admin.tick.interval",
    "distributed.admin.system-monitor.interval",
    "distributed.admin.system-monitor.disk",
)
DASK_WORKER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "10s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TOP_PAD_": str(PAD_BYTES),
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": str(TRIM_BYTES),
}

#: The LocalCluster's workers are forked from a fork server (``multiprocessing``'s
#: ``forkserver``: a single-threaded process started once, so no thread of the caller is
#: forked) rather than spawned. Measured (2 workers, after a stress run): ``cluster.close()``
#: 0.04-0.09 s against 0.5-1.2 s for spawned workers, whose interpreters tear down every
#: module and heap on exit; start 0.51-0.58 s against 0.56-0.72 s (one import of Dask in
#: the server, not one per worker). Where the platform has no fork server: spawned.
START_METHOD = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"

#: The largest batch of jobs in one Dask task (see :func:`batch_sizes`).
LARGEST_BATCH = 8


@dataclass(frozen=True)
class DaskTuning:
    """How ``run_dask`` hands out the jobs (defaults: the measured choices above; the
    benchmark runs ``DaskTuning.previous()``, the way before them). ``quiet_loop``: the
    tick and system-monitor settings of ``DASK_WORKER_CONFIG``."""

    largest_batch: int = LARGEST_BATCH
    start_method: str = START_METHOD
    quiet_loop: bool = True

    @staticmethod
    def previous() -> DaskTuning:
        """Spawned workers, one task per job, Dask's event-loop defaults."""
        return DaskTuning(largest_batch=1, start_method="spawn", quiet_loop=False)

    def config(self) -> dict[str, Any]:
        """The Dask configuration a LocalCluster is started with."""
        loud = () if self.quiet_loop else _LOOP_KEYS
        out = {k: v for k, v in DASK_WORKER_CONFIG.items() if k not in loud}
        return out | {"distributed.worker.multiprocessing-method": self.start_method}


def batch_sizes(jobs: int, workers: int, largest: int = LARGEST_BATCH) -> list[int]:
    """How many jobs each Dask task runs, in the order the tasks are run: guided
    self-scheduling, a quarter of the remaining jobs per worker (at most ``largest``, at
    least 1), so the batches shrink to single jobs at the end and the workers finish
    together. One job per task costs ~5-9 ms of scheduling and result transfer in a Dask
    worker against ~1-2 ms in the local pool, and 0.01-0.02 CPU s of the worker's event
    loop (a stress sample: ~0.13 CPU s). Sums to ``jobs``; non-increasing."""
    if jobs < 0 or workers < 1 or largest < 1:
        raise ValueError(f"batch_sizes({jobs}, {workers}, {largest})")
    sizes, left = [], jobs
    while left > 0:
        size = max(1, min(largest, left // (4 * workers)))
        sizes.append(size)
        left -= size
    return sizes


def run_batch(fn: Callable[[J], R], jobs: Sequence[J]) -> list[R]:
    """``fn`` over a batch of jobs (one Dask task), in order."""
    return [fn(job) for job in jobs]


def _restore_environ(saved: dict[str, str]) -> None:
    """``os.environ`` back to ``saved``. Dask's nanny sets ``distributed.nanny.pre-spawn-
    environ`` in its own process (here, the caller's) before it starts a worker, and leaves
    it there: a local pool started later in the same process would inherit MALLOC_TOP_PAD_
    and the other variables from the Dask run before it."""
    for key in set(os.environ) - set(saved):
        del os.environ[key]
    for key, value in saved.items():
        if os.environ.get(key) != value:
            os.environ[key] = value


def _pre_spawn(config: dict[str, Any]) -> dict[str, str]:
    """The environment variables of ``config``'s ``distributed.nanny.pre-spawn-environ``."""
    head = "distributed.nanny.pre-spawn-environ."
    return {k[len(head) :]: str(v) for k, v in config.items() if k.startswith(head)}


def worker_facts(_: object = None) -> dict[str, Any]:
    """What a worker process runs with (for tests and benchmarks): its pid, the malloc
    and thread variables of its environment, the start method of the process, whether the
    job runs in the main thread, and (in a Dask worker) the Dask settings it was given."""
    keys = ("MALLOC_TOP_PAD_", "MALLOC_TRIM_THRESHOLD_", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
    dask_config: dict[str, Any] = {}
    if "distributed" in sys.modules:
        import dask

        names = ("distributed.worker.profile.enabled", *_LOOP_KEYS)
        dask_config = {k: dask.config.get(k, None) for k in names}
    return {
        "dask_config": dask_config,
        "pid": os.getpid(),
        "environ": {k: os.environ.get(k) for k in keys},
        "start_method": multiprocessing.get_start_method(allow_none=True),
        "main_thread": threading.current_thread() is threading.main_thread(),
    }


def run_dask(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    workers: int,
    scheduler: str | None,
    progress: ProgressFn | None,
    timeout_s: float | None,
    tuning: DaskTuning = DaskTuning(),
) -> list[R]:
    """``fn`` over ``jobs`` on Dask: a client of ``scheduler``, else a LocalCluster of
    ``workers`` single-threaded processes (started by ``tuning.start_method``). The jobs go
    in batches (:func:`batch_sizes` for the cluster's threads; ``tuning.largest_batch=1``:
    one task per job), each a task of higher priority than the smaller ones after it;
    ``progress(done, total)`` counts jobs, after every batch."""
    try:
        import distributed
    except ImportError:
        raise ModelError(
            "stress: executor 'dask' needs Dask distributed: pip install 'dask[distributed]'"
        ) from None
    import dask

    cluster = None
    environ = dict(os.environ)
    if scheduler is None:
        # The nanny takes a pre-spawn variable from the environment where it is set there
        # (e.g. Dask's MALLOC_TRIM_THRESHOLD_=65536, left by an earlier cluster): set ours.
        os.environ.update(_pre_spawn(tuning.config()))
        try:
            with dask.config.set(tuning.config()):
                cluster = distributed.LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=40,
                )
        finally:
            _restore_environ(environ)
        client = distributed.Client(cluster)
    else:
        client = distributed.Client(scheduler, timeout=timeout_s or 30)
    jobs = list(jobs)
    out: list[R] = []
    try:
        # the batches shrink towards the end of the threads that run them
        threads = workers if cluster is not None else sum(client.nthreads().values())
        futures, first = [], 0
        sizes = batch_sizes(len(jobs), max(1, threads), tuning.largest_batch)
        for k, size in enumerate(sizes):
            batch = jobs[first : first + size]
            first += size
            # Dask runs a higher priority first: the large batches, then the small ones.
            futures.append(client.submit(run_batch, fn, batch, pure=False, priority=len(sizes) - k))
        try:
            for f in distributed.as_completed(futures, timeout=timeout_s):
                out.extend(f.result())
                if progress is not None:
                    progress(len(out), len(jobs))
        except TimeoutError:
            client.cancel(futures)
            raise ModelError(
                f"stress: {len(jobs) - len(out)} of {len(jobs)} samples not done after "
                f"{timeout_s} s on Dask; raise the timeout or lower the samples"
            ) from None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
            _restore_environ(environ)  # a worker restarted by its nanny set it again
    return out
