"""Monte Carlo stress test of a cell: N randomised human motions, the ZCBF runs of each.

Every sample is a variant of the cell that differs only in the human motion (and the seed
of its sensing noise): either synthetic random reaching in a box around the task path
(random speed, seeded per sample) or a recorded take with a random placement (offset near
the task path, yaw), time shift and playback speed (``time_scale``). Each variant runs the
``zcbf`` method at every gamma, by default in the fast kinematic loop (no PyBullet, no
geometric distances; ``plant="pybullet"`` runs the cell's ``sim.mode`` in PyBullet).

Determinism: the variants are drawn in the calling process from
``numpy.random.SeedSequence(seed).spawn(N)`` (one child per sample index), before any work
is handed out; a worker only simulates the variant it is given. Results are sorted by sample
index, so the same seed gives the same aggregate whatever the executor and the number of
workers (identical JSON apart from the timing fields, see ``to_json(timings=False)``).

Executors: ``local``, a process pool (``concurrent.futures.ProcessPoolExecutor``, spawned
processes) of ``workers`` processes; ``dask``, Dask distributed — a client of the scheduler
at ``scheduler`` when given (its workers must see the cell, URDF and take files at the same
absolute paths and have isocert installed; start them with the environment that
``DASK_WORKER_CONFIG`` describes), else a ``LocalCluster`` of ``workers`` single-threaded
processes, forked from a fork server, that is closed afterwards; on Dask the samples go in
batches that shrink to single samples at the end (``stress_exec.batch_sizes``). Both start
processes as ``multiprocessing`` spawns them (the fork server too): call ``stress`` from a
script under ``if __name__ == "__main__":``.

Each variant is a complete cell file with absolute paths; the worst ones are written by
``write_stress`` as ``worst/<index>.yaml``. ``simulate_cell`` on such a file with the same
plant reproduces the sample's numbers (``isocert simulate`` runs PyBullet: in ``kinematic``
mode the point-model numbers are the same, and geometric contacts are added).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.evidence.stress_stats import violation_summary

# The parts of the stress test, each in its own module (re-exported here): drawing the
# variants, the executors, the aggregates and output files.
from isocert.jobs.stress_draw import START_CLEARANCE_M, draw_bound
from isocert.jobs.stress_draw import draw_variants as draw_variants
from isocert.jobs.stress_exec import DASK_WORKER_CONFIG as DASK_WORKER_CONFIG
from isocert.jobs.stress_exec import DaskTuning, run_dask, run_local
from isocert.jobs.stress_output import QUANTILES as QUANTILES
from isocert.jobs.stress_output import (
    _neg,
    _stats,
    _strip_timing,
    aggregate,
    run_json,
)
from isocert.jobs.stress_output import stress_junit as stress_junit
from isocert.jobs.stress_output import write_stress as write_stress
from isocert.model.build import Cell, load_cell
from isocert.model.cell import ViconMotionSpec, parse_cell
from isocert.sim.runtime import tune_malloc

FloatArray = NDArray[np.float64]
Executor = Literal["local", "dask"]
PlantKind = Literal["kinematic", "pybullet"]
ProgressFn = Callable[[int, int], None]

STRESS_VERSION = 1


@dataclass(frozen=True)
class Take:
    """A recorded take (Vicon CSV) to replay with random placement.

    Attributes:
        file: absolute path of the CSV.
        segments: region id -> segment of the take, for every region of the cell.
        anchor: the segment whose mean position is placed near the task path (default: the
            first region's).
        rotation_rpy_deg: roll and pitch of the take's frame in the cell [deg]; the yaw is
            drawn per sample and added to the third value.
        max_gap: longer tracking gaps are flagged [s].
    """

    file: Path
    segments: dict[str, str]
    anchor: str | None = None
    rotation_rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_gap: float = 0.1


def cell_takes(cell: Cell) -> tuple[Take, ...]:
    """The cell's own recorded take (if its motion is a Vicon CSV), as a stress source."""
    m = cell.spec.human.motion
    if not isinstance(m, ViconMotionSpec):
        return ()
    rpy = m.placement.rotation_rpy_deg
    return (
        Take(
            file=(cell.path.parent / m.file).resolve(),
            # chain regions (isocert.human.chains) have no single segment: not sampled here
            segments={k: v for k, v in m.segments.items() if isinstance(v, str)},
            rotation_rpy_deg=(float(rpy[0]), float(rpy[1]), float(rpy[2])),
            max_gap=m.max_gap,
        ),
    )


@dataclass(frozen=True)
class StressSettings:
    """How the N variants are drawn and run (SI units; ranges are uniform (low, high))."""

    samples: int
    seed: int
    gammas: tuple[float, ...]  # 1/s
    duration_s: float  # horizon of every run
    plant: PlantKind = "kinematic"
    solver: str = "daqp"
    recorded_fraction: float = 0.5  # share of samples drawn from the takes (if any)
    reaching_margin_m: float = 0.15  # the reaching box: the task path's bounding box + this
    reaching_speed_m_s: tuple[float, float] = (0.5, 2.0)
    placement_spread_m: float = 0.25  # take anchor: a path point + uniform in +-this per axis
    yaw_deg: tuple[float, float] = (0.0, 360.0)
    time_scale: tuple[float, float] = (0.7, 1.5)
    worst: int = 5  # worst cases kept
    takes: tuple[Take, ...] = ()
    # The declared human motion bound (human.max_speed, human.max_acceleration): random
    # reaches are drawn inside it; with beyond_bound half of them beyond (their own group).
    human_max_speed_m_s: float | None = None
    human_max_acceleration_m_s2: float | None = None
    beyond_bound: bool = False
    start_clearance_m: float = START_CLEARANCE_M

    def to_json(self) -> dict[str, Any]:
        out = {k: v for k, v in vars(self).items() if k != "takes"}
        out["takes"] = [
            {"file": str(t.file), "segments": t.segments, "anchor": t.anchor} for t in self.takes
        ]
        data: dict[str, Any] = json.loads(json.dumps(out))  # tuples -> lists
        return data


@dataclass(frozen=True)
class RegionSummary:
    """One region in one run: the worst contact energy [J] against E_max [J]."""

    id: str
    worst_energy_J: float
    e_max_J: float
    contacts: int
    max_contact_speed_m_s: float

    @property
    def ratio(self) -> float:
        """E / E_max; inf for any contact energy where E_max = 0 (no contact permitted)."""
        if self.e_max_J > 0.0:
            return self.worst_energy_J / self.e_max_J
        return 0.0 if self.worst_energy_J == 0.0 else math.inf

    @property
    def passed(self) -> bool:
        return self.worst_energy_J <= self.e_max_J


@dataclass(frozen=True)
class RunSummary:
    """The zcbf run at one gamma of one sample: the numbers the aggregate is made of."""

    gamma: float
    steps: int
    regions: tuple[RegionSummary, ...]
    steps_outside_safe_set: int
    worst_safe_set_margin_m_s: float | None
    infeasible_steps: int
    fallback_steps: int
    outside_covering_steps: int
    contacts: int
    sustained_contacts: int
    cycle_time_s: float | None
    min_distance_m: float | None
    wall_s: float
    active_steps: int = 0
    completed: bool = False


@dataclass(frozen=True)
class SampleOutcome:
    """One simulated variant. ``cell`` is the variant's cell file content (absolute paths);
    ``runs_json`` the runs' ``RunResult.to_json()``."""

    index: int
    seed: int
    kind: str
    motion: dict[str, Any]
    cell: dict[str, Any]
    runs: tuple[RunSummary, ...]
    runs_json: tuple[dict[str, Any], ...]
    wall_s: float
    person_peak_speed_m_s: float = 0.0
    person_peak_acceleration_m_s2: float = 0.0
    inside_bound: bool = True
    #: CPU seconds of the whole job in its worker (parse, plan, motion, runs, results); not
    #: in the JSON (``benchmarks/stress.py`` reads it: wall times depend on the machine's load)
    cpu_s: float = 0.0

    @property
    def worst_ratio(self) -> float:
        return max((g.ratio for r in self.runs for g in r.regions), default=0.0)

    def severity(self) -> tuple[float, int, int, int]:
        """Sort key of the worst cases: energy ratio, steps outside S, infeasible, fallback."""
        return (
            self.worst_ratio,
            sum(r.steps_outside_safe_set for r in self.runs),
            sum(r.infeasible_steps for r in self.runs),
            sum(r.fallback_steps for r in self.runs),
        )

    def to_json(self, timings: bool = True) -> dict[str, Any]:
        return {
            "index": self.index,
            "seed": self.seed,
            "kind": self.kind,
            "motion": self.motion,
            "person_peak_speed_m_s": self.person_peak_speed_m_s,
            "person_peak_acceleration_m_s2": self.person_peak_acceleration_m_s2,
            "inside_bound": self.inside_bound,
            "runs": [run_json(r, timings) for r in self.runs],
        } | ({"wall_time_s": self.wall_s} if timings else {})


@dataclass(frozen=True)
class StressResult:
    """All samples (sorted by index) and how they were run."""

    cell: str
    path: str
    regions: tuple[str, ...]
    settings: StressSettings
    outcomes: tuple[SampleOutcome, ...]
    executor: str
    workers: int
    wall_s: float

    def worst_cases(self) -> tuple[SampleOutcome, ...]:
        """The ``settings.worst`` most severe samples, most severe first (ties: lower index)."""
        ranked = sorted(self.outcomes, key=lambda o: (_neg(o.severity()), o.index))
        return tuple(ranked[: self.settings.worst])

    def to_json(self, timings: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {
            "stress_version": STRESS_VERSION,
            "cell": self.cell,
            "path": self.path,
            "settings": self.settings.to_json(),
            "aggregate": aggregate(self),
            **violation_summary(self),  # runs_total, violations, the 95 % bound (issue 13)
            "worst": [
                {
                    "index": o.index,
                    "file": f"worst/{o.index}.yaml",
                    "kind": o.kind,
                    "runs": [_strip_timing(r) if not timings else r for r in o.runs_json],
                }
                for o in self.worst_cases()
            ],
            "samples": [o.to_json(timings) for o in self.outcomes],
        }
        if timings:
            minutes = self.wall_s / 60.0
            out["timing"] = {
                "executor": self.executor,
                "workers": self.workers,
                "wall_time_s": self.wall_s,
                "samples_per_minute": len(self.outcomes) / minutes if minutes > 0 else None,
                "sample_wall_time_s": _stats([o.wall_s for o in self.outcomes]),
            }
        return out


# --------------------------------------------------------------------------- drawing variants


@dataclass(frozen=True)
class _Job:
    index: int
    seed: int
    kind: str
    base_path: str
    variant: dict[str, Any]
    plant: PlantKind
    solver: str


def stress(
    cell: Cell,
    *,
    samples: int,
    seed: int = 0,
    executor: Executor = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    gammas: Sequence[float] | None = None,
    duration_s: float | None = None,
    takes: Sequence[Take] | None = None,
    plant: PlantKind = "kinematic",
    solver: str = "daqp",
    worst: int = 5,
    progress: ProgressFn | None = None,
    timeout_s: float | None = None,
    indices: Sequence[int] | None = None,
    dask_tuning: DaskTuning | None = None,
    **draw: Any,
) -> StressResult:
    """Simulate ``samples`` randomised human motions against ``cell`` (module docstring).

    Args:
        workers: processes (local pool or LocalCluster); default ``os.cpu_count()``.
        scheduler: address of a running Dask scheduler (executor ``dask`` only).
        gammas: 1/s; default the cell's ``safety.gamma``.
        duration_s: horizon of every run [s]; default the cell's ``sim.duration``, else
            2 x the task reference + 2 s (as ``simulate_cell``).
        takes: recorded takes to draw from; default the cell's own take (``cell_takes``).
        progress: ``progress(done, total)`` after each finished sample.
        timeout_s: give up (ModelError) when the samples are not all done by then.
        indices: run only these of the ``samples`` drawn (default all); a sample's draw does
            not depend on how many are drawn (``isocert.evidence.stress_stats.stress_until``).
        dask_tuning: how executor ``dask`` batches the samples and starts a LocalCluster's
            workers (default ``stress_exec.DaskTuning()``; the results do not depend on it).
        draw: other ``StressSettings`` fields (``recorded_fraction``, ``reaching_margin_m``,
            ``reaching_speed_m_s``, ``placement_spread_m``, ``yaw_deg``, ``time_scale``).
    """
    if samples < 1:
        raise ModelError(f"stress: samples = {samples}; pass samples >= 1")
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise ModelError(f"stress: workers = {workers}; pass workers >= 1")
    if scheduler is not None and executor != "dask":
        raise ModelError("stress: a scheduler address needs executor 'dask'")
    unknown = sorted(set(draw) - {f.name for f in dataclasses.fields(StressSettings)})
    if unknown:
        raise ModelError(f"stress: unknown settings {unknown}")
    settings = StressSettings(
        samples=samples,
        seed=seed,
        gammas=tuple(float(g) for g in (gammas or cell.spec.safety.gamma)),
        duration_s=float(duration_s or cell.spec.sim.duration or _default_horizon(cell)),
        plant=plant,
        solver=solver,
        worst=worst,
        takes=tuple(cell_takes(cell) if takes is None else takes),
        **({"human_max_speed_m_s": float(cell.spec.human.max_speed)} | draw_bound(cell) | draw),
    )
    _validate(settings)
    variants = draw_variants(cell, settings)
    jobs = [
        _Job(i, s, kind, str(cell.path.resolve()), v, plant, solver)
        for i, (s, kind, v) in enumerate(variants)
    ]
    if indices is not None:
        wanted = set(indices)
        if not wanted <= set(range(samples)):
            raise ModelError(f"stress: indices must lie in 0..{samples - 1}")
        jobs = [job for job in jobs if job.index in wanted]
    t0 = time.perf_counter()
    if executor == "local":
        outcomes = run_local(run_job, jobs, workers, progress, timeout_s)
    elif executor == "dask":
        tuning = dask_tuning or DaskTuning()
        outcomes = run_dask(run_job, jobs, workers, scheduler, progress, timeout_s, tuning)
    else:
        raise ModelError(f"stress: executor {executor!r}; expected 'local' or 'dask'")
    wall = time.perf_counter() - t0
    return StressResult(
        cell=cell.spec.name,
        path=str(cell.path),
        regions=tuple(r.id for r in cell.regions),
        settings=settings,
        outcomes=tuple(sorted(outcomes, key=lambda o: o.index)),
        executor=executor if scheduler is None else f"dask ({scheduler})",
        workers=workers,
        wall_s=wall,
    )


def _default_horizon(cell: Cell) -> float:
    from isocert.sim.plan import RunPlan

    return RunPlan.from_cell(cell).default_horizon_s


def run_jobs(
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    *,
    executor: Executor = "local",
    workers: int = 1,
    scheduler: str | None = None,
    progress: ProgressFn | None = None,
    timeout_s: float | None = None,
) -> list[Any]:
    """``fn(job)`` for every job on the stress executors (module doc), in completion order:
    the caller sorts. ``fn`` must be a module-level function and ``jobs`` picklable (used by
    ``isocert.jobs.sensitivity``)."""
    if executor == "local":
        return run_local(fn, list(jobs), workers, progress, timeout_s)
    if executor == "dask":
        return run_dask(fn, list(jobs), workers, scheduler, progress, timeout_s)
    raise ModelError(f"executor {executor!r}; expected 'local' or 'dask'")


def _validate(s: StressSettings) -> None:
    for name in ("reaching_speed_m_s", "yaw_deg", "time_scale"):
        lo, hi = getattr(s, name)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ModelError(f"stress: {name} = ({lo}, {hi}) must be a finite (low, high) range")
    if s.reaching_speed_m_s[0] <= 0.0 or s.time_scale[0] <= 0.0:
        raise ModelError(
            f"stress: reaching speeds {s.reaching_speed_m_s} m/s and time scales "
            f"{s.time_scale} must be > 0"
        )
    if not 0.0 <= s.recorded_fraction <= 1.0:
        raise ModelError(f"stress: recorded_fraction = {s.recorded_fraction}; pass 0..1")
    if not (s.reaching_margin_m >= 0.0 and s.placement_spread_m >= 0.0):
        raise ModelError("stress: reaching_margin_m and placement_spread_m must be >= 0 m")
    if not (math.isfinite(s.duration_s) and s.duration_s > 0.0):
        raise ModelError(f"stress: duration_s = {s.duration_s}; pass a positive horizon in s")
    if s.plant not in ("kinematic", "pybullet"):
        raise ModelError(f"stress: plant {s.plant!r}; expected 'kinematic' or 'pybullet'")
    if s.worst < 0:
        raise ModelError(f"stress: worst = {s.worst}; pass >= 0")


#: Per worker process: the base cells (by path) and one covering cache.
_BASES: dict[str, Cell] = {}
_CACHES: dict[int, Any] = {}


def run_job(job: _Job) -> SampleOutcome:
    """Simulate one variant (in a worker process); the base cell is loaded once per process."""
    from isocert.jobs.simulate import simulate_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.plan import RunPlan

    cpu0 = time.process_time()
    tune_malloc()
    base = _BASES.get(job.base_path)
    if base is None:
        base = _BASES[job.base_path] = load_cell(job.base_path)
    spec = parse_cell(job.variant, job.base_path)
    # Only the motion and sim sections differ from the base: the robot model is reused.
    cell = dataclasses.replace(base, spec=spec)
    n = spec.safety.ellipses
    cache = _CACHES.get(n)
    if cache is None:
        cache = _CACHES[n] = CoveringCache(n)
    plan = RunPlan.from_cell(cell, cache=cache)
    factory = (lambda c: plan.kinematic_plant()) if job.plant == "kinematic" else None
    t0 = time.perf_counter()
    result = simulate_cell(cell, solver=job.solver, plant_factory=factory, plan=plan)
    wall = time.perf_counter() - t0
    runs = tuple(_summary(r) for r in result.runs)
    speed = float(np.linalg.norm(result.human.velocity, axis=2).max(initial=0.0))
    accel = float(np.linalg.norm(result.human.acceleration, axis=2).max(initial=0.0))
    bound_v, bound_a = spec.human.max_speed, spec.human.max_acceleration
    return SampleOutcome(
        index=job.index,
        seed=job.seed,
        kind=job.kind,
        motion=job.variant["human"]["motion"],
        cell=job.variant,
        runs=runs,
        runs_json=tuple(r.to_json() for r in result.runs),
        wall_s=wall,
        person_peak_speed_m_s=speed,
        person_peak_acceleration_m_s2=accel,
        # 1 % slack: the minimum-jerk reach peaks at its v_max up to sampling
        inside_bound=speed <= 1.01 * bound_v and accel <= 1.01 * bound_a,
        cpu_s=time.process_time() - cpu0,
    )


def _summary(r: Any) -> RunSummary:
    inv = r.invariance
    data = r.to_json()
    return RunSummary(
        gamma=float(r.gamma),
        steps=int(r.log.steps),
        regions=tuple(
            RegionSummary(
                id=g.id,
                worst_energy_J=float(g.worst_contact_energy_J),
                e_max_J=float(g.e_max_J),
                contacts=int(g.contacts),
                max_contact_speed_m_s=float(g.max_contact_speed_m_s),
            )
            for g in r.regions
        ),
        steps_outside_safe_set=int(inv.steps_outside_safe_set),
        worst_safe_set_margin_m_s=inv.worst_safe_set_margin_m_s,
        infeasible_steps=int(inv.infeasible_steps),
        fallback_steps=int(inv.fallback_steps),
        outside_covering_steps=int(inv.steps_outside_covering),
        contacts=int(data["contacts"]),
        sustained_contacts=int(data["sustained_contacts"]),
        cycle_time_s=r.cycle_time_s,
        min_distance_m=r.min_distance_m,
        wall_s=float(r.wall_s),
        active_steps=int(inv.active_steps),
        completed=bool(r.completed),
    )
