"""``isocert simulate``: every method of a cell against the same human motion, then checks.

One call runs the baselines and the ZCBF filter at each gamma (``isocert.sim.loop`` describes
them and defines the cycle time), on one human motion sampled once, and returns typed
results; ``write_results`` writes ``results.json`` and one ``timeseries.csv`` per run.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from isocert import __version__
from isocert.errors import ModelError
from isocert.evidence.checks import (
    Contact,
    GapOverlap,
    Invariance,
    RegionOutcome,
    TaskProgress,
    contacts,
    gaps_in_window,
    geometric_contacts,
    human_speeds,
    invariance,
    path_deviation,
    region_outcome,
    safe_set_violations,
    sensing_bound_check,
    task_progress,
)
from isocert.human import HumanSamples
from isocert.jobs.preflight import preflight
from isocert.jobs.simulate_eval import attribute_point, outcome_of, pair_masses, region_of_pair
from isocert.jobs.simulate_files import (
    approach_components,
    cell_summary,
    timeseries_csv,
    write_results,
)
from isocert.jobs.simulate_pool import ProgressFn, resolve_workers, run_all
from isocert.jobs.simulate_prefetch import Prefetch, hint_name, save_hint
from isocert.jobs.simulate_share import Acquired, RunSetup, keep_coverings, warm_up
from isocert.methods import takes_gamma
from isocert.model.build import Cell
from isocert.safety.covering import CoveringCache, Key
from isocert.sim.loop import (
    CYCLE_SPEED_M_S,
    CYCLE_TOLERANCE_M,
    GEOM_SERIES_PREFIX,
    HumanTrack,
    Plant,
    RunLog,
    run,
)
from isocert.sim.plan import RunPlan
from isocert.sim.scenario import human_acceleration_bound, human_motion, human_track

__all__ = [
    "CYCLE_DEFINITION",
    "RESULTS_VERSION",
    "RunResult",
    "SimulationResult",
    "approach_components",
    "cell_summary",
    "planned_runs",
    "simulate_cell",
    "write_results",
]

RESULTS_VERSION = 1


@dataclass(frozen=True)
class RunResult:
    """One run and its checks. ``contacts`` holds every contact event, the point model's
    and every robot link's; ``min_distance_m`` is the smallest over both (None: no pair)."""

    name: str
    method: str
    gamma: float | None
    log: RunLog
    contacts: tuple[Contact, ...]
    regions: tuple[RegionOutcome, ...]
    invariance: Invariance
    path_deviation_m: tuple[float, float]
    min_distance_m: float | None
    wall_s: float
    time_scale: float
    pairs: tuple[str, ...]
    v_pfl: tuple[float, ...]  # per pair, m/s
    min_distance_control_points_m: float | None = None
    min_distance_links_m: float | None = None
    progress: TaskProgress | None = None
    gaps_in_active_window: tuple[GapOverlap, ...] = ()

    outcome: str = ""  # one sentence on the outcome (isocert.methods: Method.explain)
    method_settings: Mapping[str, Any] = field(default_factory=dict)
    sensing_bound: Mapping[str, Any] | None = None  # sensing_bound_record
    #: the text of timeseries.csv, formatted in the run's worker (``prepare_files``)
    timeseries: str | None = field(default=None, repr=False, compare=False)

    @property
    def cycle_time_s(self) -> float | None:
        """The loop's cycle time, only if every target of the task was reached in order."""
        if self.progress is not None and not self.progress.complete:
            return None
        return self.log.cycle_time_s

    @property
    def completed(self) -> bool:
        return self.cycle_time_s is not None

    def to_json(self) -> dict[str, Any]:
        dev_max, dev_rms = self.path_deviation_m
        # Against the nominal trajectory at the same time: lag counts here, not above.
        lag = np.linalg.norm(self.log.x_task - self.log.x_nominal, axis=1)
        track_max = float(lag.max()) if lag.size else 0.0
        track_rms = float(np.sqrt(np.mean(lag * lag))) if lag.size else 0.0
        return {
            "name": self.name,
            "method": self.method,
            "gamma": self.gamma,
            "sim_time_s": float(self.log.t[-1]) if len(self.log.t) else 0.0,
            "steps": int(self.log.steps),
            "cycle_time_s": self.cycle_time_s,
            "completed": self.completed,
            "task_progress": None if self.progress is None else self.progress.to_json(),
            "min_distance_m": self.min_distance_m,
            "min_distance_control_points_m": self.min_distance_control_points_m,
            "min_distance_links_m": self.min_distance_links_m,
            "path_deviation_m": {"max": dev_max, "rms": dev_rms},
            "tracking_error_m": {"max": track_max, "rms": track_rms},
            "contacts": len(self.contacts),
            "sustained_contacts": int(sum(c.sustained for c in self.contacts)),
            "contact_events": [c.to_json(self.pairs) for c in self.contacts],
            "regions": [r.to_json() for r in self.regions],
            "invariance": self.invariance.to_json(),
            "human_gaps_in_active_window": [g.to_json() for g in self.gaps_in_active_window],
            "sensing_bound": None if self.sensing_bound is None else dict(self.sensing_bound),
            "time_scale": self.time_scale,
            "outcome": self.outcome,
            "method_settings": dict(self.method_settings),
            "wall_time_s": self.wall_s,
        }


@dataclass(frozen=True)
class SimulationResult:
    cell: Cell
    runs: tuple[RunResult, ...]
    human: HumanSamples
    seed: int
    solver: str
    mode: str
    covering_builds: int
    covering_build_s: float
    nominal_path: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {
            "results_version": RESULTS_VERSION,
            "isocert_version": __version__,
            "cell": cell_summary(self.cell),
            "limits": [r.limits.to_json() for r in self.cell.regions],
            "settings": {
                "safety": self.cell.spec.safety.model_dump(mode="json"),
                "controller": self.cell.spec.controller.model_dump(mode="json"),
                "sensing": self.cell.spec.human.sensing.model_dump(mode="json"),
                "sim": self.cell.spec.sim.model_dump(mode="json"),
                "cycle_time_definition": CYCLE_DEFINITION,
            },
            "seed": self.seed,
            "solver": self.solver,
            "mode": self.mode,
            "dt_s": self.cell.spec.controller.dt,
            "pairs": list(self.cell.pair_names),
            "human": {
                "source": self.human.source,
                "speeds": [h.to_json() for h in human_speeds(self.human)],
                "gaps": [
                    {
                        "id": g.name,
                        "segment": g.segment,
                        "gaps": g.gaps,
                        "missing_frames": g.missing_frames,
                        "interpolated_frames": g.interpolated_frames,
                        "longest_gap_s": g.longest_gap_s,
                        "flagged_s": [list(f) for f in g.flagged_s],
                    }
                    for g in self.human.gaps
                ],
                "plausibility": [p.to_dict() for p in self.human.plausibility],
            },
            "coverings": {"built": self.covering_builds, "build_time_s": self.covering_build_s},
            "runs": [r.to_json() for r in self.runs],
        }


CYCLE_DEFINITION = (
    f"first time at which the run's reference has finished and the task point is within "
    f"{CYCLE_TOLERANCE_M * 1000:g} mm of the final waypoint, slower than {CYCLE_SPEED_M_S:g} m/s"
)


def planned_runs(
    cell: Cell, gammas: Sequence[float] | None, methods: Sequence[str] | None = None
) -> list[tuple[str, float | None]]:
    """(method name, gamma) of every run, in order: baselines first (in the order of
    ``methods``, default the cell's ``sim.methods``), then each filtered method per gamma."""
    names = list(cell.spec.sim.methods if methods is None else methods)
    filtered = [n for n in names if takes_gamma(n)]
    out: list[tuple[str, float | None]] = [(m, None) for m in names if m not in filtered]
    for m in filtered:
        out += [(m, float(g)) for g in (gammas or cell.spec.safety.gamma)]
    return out


def simulate_cell(
    cell: Cell,
    *,
    gammas: Sequence[float] | None = None,
    solver: str = "daqp",
    seed: int | None = None,
    duration_s: float | None = None,
    plant_factory: Callable[[Cell], Plant] | None = None,
    on_progress: ProgressFn | None = None,
    cache: CoveringCache | None = None,
    methods: Sequence[str] | None = None,
    plan: RunPlan | None = None,
    workers: int | None = 1,
    prepare_files: bool = False,
) -> SimulationResult:
    """Run every planned method on ``cell``; returns the logs and the checks.

    By default every run executes in a PyBullet world (``sim.mode`` kinematic or dynamic)
    that also logs the geometric distances; ``plant_factory`` instead runs the pure
    kinematic loop with the plant it builds (no PyBullet, no geometric distances);
    ``on_progress(run index, steps done, steps in total)`` drives a progress bar (called
    from this thread, also when the runs execute in workers). ``methods``
    replaces the cell's ``sim.methods`` (names of ``isocert.methods.METHODS``). A method that
    cannot run on the cell (a speed cap at v_PFL = 0) is a CellError on ``sim.methods``.
    The horizon is the same for every method, so they all see the same human motion:
    ``duration_s``, else ``sim.duration``, else 2 x the slowest planned reference + 2 s.
    ``plan`` is the cell's ``RunPlan`` when the caller has one (else built here, with
    ``cache``; ``cache`` is ignored when ``plan`` is given: the plan holds its cache).
    ``workers``: the runs in a pool of that many forked processes (None: min(cores, runs);
    1: in this process; ``isocert.jobs.simulate_pool``); the results are the same either
    way, and the coverings the workers read or built end in the plan's cache.
    ``prepare_files``: each run's ``timeseries.csv`` is formatted where the run executed
    (``RunResult.timeseries``), so ``write_results`` only writes it.
    """
    preflight(cell, gammas=gammas, duration_s=duration_s, seed=seed, motion=False)
    seed = cell.spec.sim.seed if seed is None else seed
    rp = plan if plan is not None else RunPlan.from_cell(cell, cache=cache)
    if rp.cell is not cell:
        raise ModelError("simulate: the run plan is of another cell")
    runs = planned_runs(cell, gammas, methods)
    configured = {name: rp.method(name) for name, _ in runs}
    horizon = float(duration_s) if duration_s is not None else rp.horizon_s(configured.values())
    cache = rp.cache
    n = resolve_workers(workers, len(runs))
    hint = hint_name(cell, runs, horizon, seed) if n > 1 else ""
    ahead = Prefetch.start(cache, hint) if n > 1 else None  # beside the motion and warm-up
    try:
        truth, seen = human_motion(cell, horizon, seed)
        order, bound = [r.id for r in cell.regions], cell.spec.human.sensing.bound
        track = human_track(truth, seen, order, bound=bound)
        setup = RunSetup(
            cell, rp, tuple(runs), configured, track, truth, pair_masses(cell), solver,
            plant_factory, prepare_files,
        )  # fmt: skip
        warm_built = warm_up(setup) if n > 1 else {}
        if ahead is not None:
            ahead.into(cache)
    except BaseException:
        if ahead is not None:
            ahead.stop()
        raise
    known = set(cache.held_keys())
    done = run_all(
        setup, len(runs), _one_run, workers=n, total_steps=track.steps,
        on_progress=on_progress, labels=[_label(name, g) for name, g in runs],
    )  # fmt: skip
    builds, build_s = cache.builds, cache.build_seconds  # in this process (serial: all)
    if n > 1:
        more, more_s = keep_coverings(cache, known, warm_built, [a for _, a, _ in done])
        builds, build_s = builds + more, build_s + more_s
        save_hint(cache, hint, [k for _, _, used in done for k in used])
    return SimulationResult(
        cell=cell,
        runs=tuple(r for r, _, _ in done),
        human=truth,
        seed=seed,
        solver=solver,
        mode=cell.spec.sim.mode,
        covering_builds=builds,
        covering_build_s=build_s,
        nominal_path=rp.nominal_path,
    )


def sensing_bound_record(
    cell: Cell, track: HumanTrack, truth: HumanSamples, t: np.ndarray
) -> dict[str, Any]:
    """The run's sensing-bound check (``isocert.evidence.checks.sensing_bound_check``) over
    its steps ``t`` (s), with what the widening rested on: the camera, the margin, whether
    the bound was applied, the person's acceleration and speed bounds."""
    T = len(t)
    order = [r.id for r in cell.regions]
    s = cell.spec.human.sensing
    bound = track.seen_bound[:T] if track.seen_bound is not None else np.zeros((T, len(order)))
    tracked = truth.valid[:T][:, [truth.names.index(i) for i in order]]
    check = sensing_bound_check(
        tuple(order), np.asarray(t, dtype=np.float64), track.true_position[:T],
        track.seen_position[:T], bound + s.margin, tracked,
    )  # fmt: skip
    return check.to_json() | {
        "camera": {"rate_hz": s.rate_hz, "noise_std_m": s.noise_std, "latency_s": s.latency},
        "bound_applied": track.seen_bound is not None,
        "margin_m": s.margin,
        "max_acceleration_m_s2": human_acceleration_bound(cell),
        "max_speed_m_s": float(cell.spec.human.max_speed),
    }


def _label(name: str, gamma: float | None) -> str:
    return name if gamma is None else f"{name}_gamma{gamma:g}"


def _one_run(
    s: RunSetup, i: int, progress: Callable[[int], None] | None
) -> tuple[RunResult, Acquired, tuple[Key, ...]]:
    """Run i of the plan and its checks; with the coverings the run added to the cache
    (each with True if it was built, False if read and verified from the store) and the
    keys this process's cache was asked for so far."""
    cell, rp, track = s.cell, s.plan, s.track
    before = set(rp.cache.held_keys())
    builds_before = set(rp.cache.built_keys)
    name, gamma = s.runs[i]
    method = s.methods[name]
    label = _label(name, gamma)
    enabled = method.filtered and cell.spec.safety.filter == "zcbf"
    safety = rp.make_filter(gamma or 1.0, enabled=enabled, solver=s.solver)
    scale = method.planned_duration_s(rp.reference) / max(rp.reference.duration_s, rp.dt)
    spec = rp.run_spec(method, track.steps, gamma=gamma)
    t0 = time.perf_counter()
    if s.plant_factory is None:
        from isocert.sim.world_log import run_in_pybullet  # lazy: imports pybullet

        log = run_in_pybullet(spec, safety, track, cell, progress=progress)
    else:
        plant = rp.check_plant(s.plant_factory(cell))
        log = run(spec, safety, track, plant, progress=progress)
    wall = time.perf_counter() - t0
    result = _evaluate(
        cell, label, name, gamma, log, safety, s.mu, rp.nominal_path, wall, scale, rp.targets,
        s.truth,
    )  # fmt: skip
    sentence = method.explain(outcome_of(cell, result, rp.frame_ids, track))
    result = replace(
        result,
        outcome=sentence,
        method_settings=dict(method.settings()),
        sensing_bound=sensing_bound_record(cell, track, s.truth, log.t),
    )
    if s.prepare_files:
        result = replace(result, timeseries=timeseries_csv(cell, s.truth, result))
    added = tuple(
        (rp.cache.normalised_of(k), k in rp.cache.built_keys and k not in builds_before)
        for k in rp.cache.held_keys()
        if k not in before
    )
    return result, added, tuple(rp.cache.used)


def _evaluate(
    cell: Cell,
    name: str,
    method: str,
    gamma: float | None,
    log: RunLog,
    safety: Any,
    mu: np.ndarray,
    nominal_path: np.ndarray,
    wall: float,
    scale: float,
    targets: np.ndarray,
    human: HumanSamples,
) -> RunResult:
    outside, margin, active = safe_set_violations(log, safety)
    pair_region = region_of_pair(cell)
    pair_regions = tuple(cell.regions[r].id for r in pair_region)
    pair_points = tuple(c.frame for c in cell.control_points for _ in cell.regions)
    events = [
        attribute_point(cell, c, log, human, float(mu[c.pair]))
        for c in contacts(log, mu, pair_regions, pair_points)
    ]
    geometric = {
        region.id: geometric_contacts(
            log,
            region.id,
            region.limits.reduced_mass_kg,
            human.velocity[:, human.names.index(region.id)],
        )
        for region in cell.regions
    }
    outcomes = []
    for r, region in enumerate(cell.regions):
        mine = [c for c in events if pair_region[c.pair] == r]
        outcomes.append(
            region_outcome(
                region.id,
                region.limits.e_max_J,
                region.limits.v_pfl_m_s,
                mine,
                geometric[region.id],
            )
        )
    every = events + [c for g in geometric.values() for c in (g or [])]
    every.sort(key=lambda c: (c.start_s, c.region, c.robot_part))
    geom_min = [
        float(v.min()) for k, v in log.extra.items() if k.startswith(GEOM_SERIES_PREFIX) and v.size
    ]
    cp_min = float(log.d.min()) if log.d.size else None
    links_min = min(geom_min) if geom_min else None
    both = [x for x in (cp_min, links_min) if x is not None]
    return RunResult(
        name=name,
        method=method,
        gamma=gamma,
        log=log,
        contacts=tuple(every),
        regions=tuple(outcomes),
        invariance=invariance(log, outside, margin, active),
        path_deviation_m=path_deviation(log.x_task, nominal_path),
        min_distance_m=min(both) if both else None,
        min_distance_control_points_m=cp_min,
        min_distance_links_m=links_min,
        wall_s=wall,
        time_scale=scale,
        pairs=cell.pair_names,
        v_pfl=tuple(float(v) for v in safety.pairs.v_pfl),
        progress=task_progress(log.x_task, targets),
        gaps_in_active_window=gaps_in_window(human, log.t, log.active),
    )
