"""Executors of the stress test (``isocert.jobs.stress``): a local process pool and Dask.

Both call ``fn(job)`` for every job in worker processes started by spawning, and return the
outcomes in completion order (the caller sorts them by sample index)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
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
#: both executors. MALLOC_ARENA_MAX=1 was tried and is slower (page faults). An external
#: cluster needs the same: start its workers with DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=
#: False, MALLOC_TRIM_THRESHOLD_=134217728 and MALLOC_TOP_PAD_=67108864 in their environment.
DASK_WORKER_CONFIG: dict[str, Any] = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TOP_PAD_": str(PAD_BYTES),
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": str(TRIM_BYTES),
}


def run_dask(
    fn: Callable[[J], R],
    jobs: Sequence[J],
    workers: int,
    scheduler: str | None,
    progress: ProgressFn | None,
    timeout_s: float | None,
) -> list[R]:
    """``fn`` over ``jobs`` on Dask: a client of ``scheduler``, else a LocalCluster."""
    try:
        import distributed
    except ImportError:
        raise ModelError(
            "stress: executor 'dask' needs Dask distributed: pip install 'dask[distributed]'"
        ) from None
    import dask

    cluster = None
    if scheduler is None:
        with dask.config.set(DASK_WORKER_CONFIG):
            cluster = distributed.LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=40,
            )
        client = distributed.Client(cluster)
    else:
        client = distributed.Client(scheduler, timeout=timeout_s or 30)
    out: list[R] = []
    try:
        futures = client.map(fn, list(jobs), pure=False)
        try:
            done = distributed.as_completed(futures, timeout=timeout_s)
            for k, f in enumerate(done, start=1):
                out.append(f.result())
                if progress is not None:
                    progress(k, len(jobs))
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
    return out
