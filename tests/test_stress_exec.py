"""The stress executors (``isocert.jobs.stress_exec``): the environment a Dask worker gets,
the caller's environment left as it was, the batches the samples go in, and progress."""

from __future__ import annotations

import os

import pytest

from isocert.jobs.stress_exec import (
    DaskTuning,
    batch_sizes,
    run_batch,
    run_dask,
    run_local,
    worker_facts,
)
from isocert.sim.runtime import PAD_BYTES, TRIM_BYTES


def test_batch_sizes_shrink_to_single_jobs() -> None:
    # 2 workers: a quarter of the remaining jobs per worker (left // 8), at most 8, at least 1
    assert batch_sizes(60, 2) == [7, 6, 5, 5, 4, 4, 3, 3, 2, 2, 2, 2] + [1] * 15
    # 300 samples: 30 batches of 8 while more than 64 are left, then 7, 6, 5, 5, 4, ...
    assert batch_sizes(300, 2)[:31] == [8] * 30 + [7] and len(batch_sizes(300, 2)) == 57
    assert batch_sizes(5, 2) == [1, 1, 1, 1, 1]
    assert batch_sizes(0, 2) == []
    assert batch_sizes(40, 1, largest=3) == [3] * 10 + [2, 2] + [1] * 6
    assert batch_sizes(10, 2, largest=1) == [1] * 10
    for n in (1, 7, 100, 300, 1001):
        for w in (1, 2, 3, 8):
            sizes = batch_sizes(n, w)
            assert sum(sizes) == n
            assert all(1 <= s <= 8 for s in sizes)
            assert sizes == sorted(sizes, reverse=True)
            assert sizes[-min(n, 4 * w) :] == [1] * min(n, 4 * w)
    with pytest.raises(ValueError):
        batch_sizes(3, 0)
    with pytest.raises(ValueError):
        batch_sizes(3, 2, largest=0)


def test_the_tuning_sets_the_quiet_event_loop_and_the_start_method() -> None:
    now, before = DaskTuning().config(), DaskTuning.previous().config()
    assert now["distributed.admin.tick.interval"] == "500ms"
    assert now["distributed.admin.system-monitor.interval"] == "10s"
    assert now["distributed.admin.system-monitor.disk"] is False
    assert now["distributed.worker.multiprocessing-method"] == DaskTuning().start_method
    assert not any(k.startswith("distributed.admin.") for k in before)
    assert before["distributed.worker.multiprocessing-method"] == "spawn"
    for config in (now, before):  # the profiler off and the malloc settings in both
        assert config["distributed.worker.profile.enabled"] is False
        assert config["distributed.nanny.pre-spawn-environ.MALLOC_TOP_PAD_"] == str(PAD_BYTES)


def test_run_batch_keeps_the_order() -> None:
    assert run_batch(str, [3, 1, 2]) == ["3", "1", "2"]


def test_a_dask_worker_gets_the_malloc_settings_and_the_caller_keeps_its_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    pytest.importorskip("distributed")
    # Dask's own default, as an earlier cluster in this process leaves it in the environment
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "65536")
    before = dict(os.environ)
    seen: list[tuple[int, int]] = []
    facts = run_dask(worker_facts, list(range(20)), 2, None, lambda d, t: seen.append((d, t)), 240)
    # every job ran once; progress counts jobs, after each batch, up to all of them
    assert len(facts) == 20
    done = [d for d, _ in seen]
    assert done == sorted(done) and done[-1] == 20 and all(t == 20 for _, t in seen)
    assert len(seen) == len(batch_sizes(20, 2)) < 20
    assert len({f["pid"] for f in facts}) <= 2
    for f in facts:
        assert f["environ"]["MALLOC_TOP_PAD_"] == str(PAD_BYTES)
        assert f["environ"]["MALLOC_TRIM_THRESHOLD_"] == str(TRIM_BYTES)
        assert f["environ"]["OMP_NUM_THREADS"] == "1"
        assert f["start_method"] == DaskTuning().start_method
        assert f["main_thread"] is False  # Dask runs tasks in a worker thread
        assert f["dask_config"] == {
            "distributed.worker.profile.enabled": False,
            "distributed.admin.tick.interval": "500ms",
            "distributed.admin.system-monitor.interval": "10s",
            "distributed.admin.system-monitor.disk": False,
        }
    # the nanny set the variables in this process to start its workers: restored
    assert dict(os.environ) == before
    # so a local pool started afterwards does not inherit them
    local = run_local(worker_facts, [0], 1, None, 240)
    assert local[0]["environ"]["MALLOC_TOP_PAD_"] == before.get("MALLOC_TOP_PAD_")
    assert local[0]["environ"]["MALLOC_TRIM_THRESHOLD_"] == "65536"
    assert local[0]["start_method"] == "spawn" and local[0]["main_thread"] is True
    assert local[0]["dask_config"] == {}


def test_the_previous_dask_way_still_runs() -> None:
    """``DaskTuning.previous()`` (the benchmark's comparison): spawned, one task per job."""
    pytest.importorskip("distributed")
    seen: list[tuple[int, int]] = []
    facts = run_dask(
        worker_facts, [0, 1, 2], 2, None, lambda d, t: seen.append((d, t)), 240,
        DaskTuning.previous(),
    )  # fmt: skip
    assert seen == [(1, 3), (2, 3), (3, 3)]
    assert {f["start_method"] for f in facts} == {"spawn"}
    assert {f["environ"]["MALLOC_TOP_PAD_"] for f in facts} == {str(PAD_BYTES)}
    assert {f["dask_config"]["distributed.admin.tick.interval"] for f in facts} == {"20ms"}
