"""What the runs of ``isocert simulate`` share when they execute in forked workers.

- **The compiled kernels**: loading numba's cached machine code takes ~1-2 s in a fresh
  process; :func:`warm_up` does it once in the parent before the fork, so no worker repeats it.
- **The coverings**: a worker reads (and verifies) or builds the coverings its runs need in
  its own copy of the cache; :func:`keep_coverings` puts them in the parent's cache, so a
  later call in the same process reads none of them again, and counts the builds as the
  serial runs would have counted them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Set
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from isocert.errors import IsocertError
from isocert.evidence.nearest import nearest_distances
from isocert.human import HumanSamples
from isocert.jobs.float_text import csv_table
from isocert.model.build import Cell
from isocert.safety.covering import CoveringCache, Key, NormalisedCovering
from isocert.sim.loop import HumanTrack, Plant
from isocert.sim.plan import RunPlan

#: The coverings a run added to its process's cache, each with True if it was built there
#: (False: read from the store and verified).
Acquired = tuple[tuple[NormalisedCovering, bool], ...]


@dataclass(frozen=True)
class RunSetup:
    """What every run of ``simulate_cell`` reads (a forked worker inherits it);
    ``prepare_files``: format the run's timeseries.csv where it ran."""

    cell: Cell
    plan: RunPlan
    runs: tuple[tuple[str, float | None], ...]
    methods: Mapping[str, Any]
    track: HumanTrack
    truth: HumanSamples
    mu: np.ndarray
    solver: str
    plant_factory: Callable[[Cell], Plant] | None
    prepare_files: bool = False


def warm_up(s: RunSetup) -> dict[Key, NormalisedCovering]:
    """Before the fork: load once what every worker would otherwise load on its own, the
    compiled kernels of the hot path (~1-2 s from numba's disk cache): a fresh filter of the
    first filtered run takes one step at the start pose with the first human sample (the
    kernels of a far person), one with every region 1 cm outside contact with its control
    point (those of an active pair: rows, covering slots), and the true-state bounds.

    The step uses a cache of its own (same disk store, the plan's coverings copied in), so
    the plan's cache holds only what the runs need; returns the coverings it built."""
    nearest_distances(np.zeros((1, 3)), np.zeros((1, 3)))  # path_deviation's kernel, once
    csv_table(np.ones((1, 1)))  # timeseries.csv's
    filtered = [g for name, g in s.runs if s.methods[name].filtered]
    if not filtered or s.cell.spec.safety.filter != "zcbf":
        return {}
    own = CoveringCache(s.plan.cache.n, store=s.plan.cache.store)
    for key in s.plan.cache.held_keys():
        own.adopt(s.plan.cache.normalised_of(key))
    rp, track, robot = replace(s.plan, cache=own), s.track, s.cell.robot
    safety = rp.make_filter(filtered[0] or 1.0, enabled=True, solver=s.solver)
    q, zero = np.array(s.cell.initial_q, dtype=float), np.zeros(robot.n)
    kin = robot.point_kinematics(q, zero, rp.frame_ids)
    safety.step(
        kin, q, zero, rp.task_point, np.zeros(3),
        track.seen_position[0], track.seen_velocity[0], track.seen_acceleration[0],
    )  # fmt: skip
    pairs = safety.pairs
    near = np.array(track.seen_position[0], dtype=np.float64)  # (R, 3) m
    for c, r, radius in zip(pairs.point_index, pairs.region_index, pairs.radius, strict=True):
        near[r] = kin.position[c] + np.array([radius + 0.01, 0.0, 0.0])
    still = np.zeros_like(near)
    try:  # a made-up state: what it cannot do, the runs will load themselves
        safety.step(kin, q, zero, rp.task_point, np.zeros(3), near, still, still)
        safety.pair_bounds(kin, zero, near, still, true_radius=True)
    except IsocertError:
        pass
    return {k: own.normalised_of(k) for k in own.built_keys}


def keep_coverings(
    cache: CoveringCache,
    known: Set[Key],
    warm_built: dict[Key, NormalisedCovering],
    acquired: Iterable[Acquired],
) -> tuple[int, float]:
    """Put the coverings the runs needed (``acquired``, one per run, from the workers) in
    ``cache``; returns (builds, build seconds) to add to ``cache``'s own counts.

    Counted as built: a covering not held before the call (``known``) that some process built
    during it (a worker, or the warm-up, whose file another worker may then have read): the
    serial runs would have built each of them once, here or in an earlier run."""
    acquired = list(acquired)
    used = {nc.key: nc for run in acquired for nc, _ in run}
    built = warm_built | {nc.key: nc for run in acquired for nc, was in run if was}
    builds, seconds = 0, 0.0
    for key, nc in used.items():
        cache.adopt(nc)
        if key in built and key not in known:
            builds += 1
            seconds += built[key].build_seconds
    return builds, seconds
