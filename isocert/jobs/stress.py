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
processes that is closed afterwards. Both start processes by spawning: call ``stress`` from a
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
import multiprocessing
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import NDArray

from isocert.errors import CellError, ModelError
from isocert.evidence.stress_stats import violation_summary
from isocert.files import atomic_write
from isocert.model.build import Cell, load_cell
from isocert.model.cell import ViconMotionSpec, parse_cell
from isocert.sim.runtime import PAD_BYTES, TRIM_BYTES, tune_malloc

FloatArray = NDArray[np.float64]
Executor = Literal["local", "dask"]
PlantKind = Literal["kinematic", "pybullet"]
ProgressFn = Callable[[int, int], None]

STRESS_VERSION = 1
#: Quantiles of the reported distributions (inverted CDF: always a sampled value).
QUANTILES = (0.5, 0.9, 0.99)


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


#: Clearance between every region sphere and every control-point sphere at t = 0 [m]: no
#: sample starts in contact (a contact at t = 0 has no impact the robot could have avoided).
START_CLEARANCE_M = 0.05
#: Redraws of a sample whose person starts too close to the robot before giving up.
MAX_START_REDRAWS = 50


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
            "runs": [_run_json(r, timings) for r in self.runs],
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
            "aggregate": _aggregate(self),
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


def draw_variants(cell: Cell, settings: StressSettings) -> list[tuple[int, str, dict[str, Any]]]:
    """(seed, kind, cell file content) of every sample, in index order (module docstring)."""
    from isocert.sim.plan import RunPlan

    path = RunPlan.from_cell(cell).nominal_path  # (T, 3) m, every control step
    takes = [_TakeInfo.read(t, cell) for t in settings.takes]
    base = cell.spec.model_dump(mode="json")
    base["robot"]["urdf"] = str(cell.urdf_path)
    base["sim"]["methods"] = ["zcbf"]
    base["sim"]["duration"] = settings.duration_s
    base["safety"]["gamma"] = list(settings.gammas)
    offsets = _offsets(cell)
    out = []
    children = np.random.SeedSequence(settings.seed).spawn(settings.samples)
    for index, child in enumerate(children):
        rng = np.random.default_rng(child)
        for _ in range(MAX_START_REDRAWS):
            seed = int(rng.integers(0, 2**31 - 1))
            if takes and rng.random() < settings.recorded_fraction:
                take = takes[int(rng.integers(0, len(takes)))]
                kind, motion = take.name, take.motion(rng, path, settings)
            else:
                kind, motion = "random_reaching", _reaching(rng, path, settings, seed, offsets)
            variant = json.loads(json.dumps(base))
            variant["human"]["motion"] = motion
            variant["sim"]["seed"] = seed
            if _start_clear(cell, variant, seed, settings.start_clearance_m):
                break
        else:
            raise ModelError(
                f"stress: sample {index}: {MAX_START_REDRAWS} draws all started the person "
                f"within {settings.start_clearance_m} m of a control point; widen the reaching "
                "box (reaching_margin_m) or move the task path"
            )
        variant["name"] = f"{cell.spec.name[:32]}-stress-{settings.seed}-{index}"  # a safe name
        out.append((seed, kind, variant))
    return out


def draw_bound(cell: Cell) -> dict[str, float]:
    """The declared human acceleration bound of ``cell`` as a StressSettings field."""
    return {"human_max_acceleration_m_s2": float(cell.spec.human.max_acceleration)}


def _start_clear(cell: Cell, variant: dict[str, Any], seed: int, clearance: float) -> bool:
    """Every region sphere starts at least ``clearance`` m from every control-point sphere
    (at the robot's initial configuration)."""
    from isocert.sim.scenario import motion_source

    try:
        v = dataclasses.replace(cell, spec=parse_cell(variant, str(cell.path)))
        source = motion_source(v, seed)
        at0 = source.sample(np.zeros(1)).position[0]  # (R, 3), the source's order
    except (CellError, ModelError):
        return True  # the run itself reports the problem
    ids = [c.frame_id for c in cell.control_points]
    kin = cell.robot.point_kinematics(cell.initial_q, np.zeros(cell.robot.n), ids)
    names = list(source.names)
    for c, point in enumerate(cell.control_points):
        for region in cell.regions:
            gap = float(np.linalg.norm(kin.position[c] - at0[names.index(region.id)]))
            if gap - point.radius_m - region.radius_m < clearance:
                return False
    return True


def _offsets(cell: Cell) -> dict[str, list[float]]:
    """The cell's own offsets of the regions from the moving point (synthetic motions)."""
    offsets = getattr(cell.spec.human.motion, "offsets", None) or {}
    return {k: [float(x) for x in v] for k, v in offsets.items()}


def _reaching(
    rng: np.random.Generator,
    path: FloatArray,
    s: StressSettings,
    seed: int,
    offsets: dict[str, list[float]],
) -> dict[str, Any]:
    lo = path.min(axis=0) - s.reaching_margin_m
    hi = path.max(axis=0) + s.reaching_margin_m
    v_lo, v_hi = s.reaching_speed_m_s
    a_max: float | None = None
    bound = s.human_max_speed_m_s
    if bound is not None:
        beyond = s.beyond_bound and rng.random() < 0.5
        if beyond:  # beyond the declared bound: their own group in the verdict
            v_lo, v_hi = bound, max(v_hi, 1.5 * bound)
        else:
            v_lo, v_hi = min(v_lo, 0.5 * bound), min(v_hi, bound)
            a_max = s.human_max_acceleration_m_s2
    motion = {
        "type": "random_reaching",
        "box_min": [float(x) for x in lo],
        "box_max": [float(x) for x in hi],
        "v_max": float(rng.uniform(v_lo, v_hi)),
        "seed": seed,
        "offsets": offsets,
    }
    if a_max is not None:
        motion["a_max"] = float(a_max)
    return motion


@dataclass(frozen=True)
class _TakeInfo:
    take: Take
    name: str
    anchor: FloatArray  # mean position of the anchor segment, take frame [m]
    duration_s: float

    @staticmethod
    def read(t: Take, cell: Cell) -> _TakeInfo:
        from isocert.human import read_vicon_csv

        ids = [r.id for r in cell.regions]
        missing = sorted(set(ids) - set(t.segments))
        if missing:
            raise CellError(
                str(t.file), "segments", f"a segment for every region of the cell; none for "
                f"{missing}"
            )  # fmt: skip
        try:
            rec = read_vicon_csv(t.file)
        except ModelError as exc:
            raise CellError(str(t.file), "", str(exc)) from None
        segment = t.anchor or t.segments[ids[0]]
        if segment not in rec.segments:
            raise CellError(
                str(t.file), "anchor", f"a segment of the take ({sorted(rec.segments)}); "
                f"got {segment!r}"
            )  # fmt: skip
        pos = rec.segments[segment]
        tracked = ~np.isnan(pos).any(axis=1)
        if not tracked.any():
            raise CellError(str(t.file), "anchor", f"segment {segment!r} is never tracked")
        name = f"{t.file.parent.name}/{t.file.name}"
        duration = float(rec.t[-1] - rec.t[0])
        return _TakeInfo(t, name, pos[tracked].mean(axis=0), duration)

    def motion(
        self, rng: np.random.Generator, path: FloatArray, s: StressSettings
    ) -> dict[str, Any]:
        roll, pitch, yaw0 = self.take.rotation_rpy_deg
        yaw = float(rng.uniform(*s.yaw_deg))
        time_scale = float(rng.uniform(*s.time_scale))
        target = path[int(rng.integers(0, path.shape[0]))] + rng.uniform(
            -s.placement_spread_m, s.placement_spread_m, size=3
        )
        rpy = np.radians([roll, pitch, yaw0 + yaw])
        offset = target - _rotation(rpy) @ self.anchor
        # Start anywhere in the take that leaves a full horizon of it (take time skipped).
        room = max(self.duration_s - s.duration_s * time_scale, 0.0)
        start_at = float(rng.uniform(0.0, room))
        return {
            "type": "vicon_csv",
            "file": str(self.take.file),
            "segments": dict(self.take.segments),
            "placement": {
                "offset": [float(x) for x in offset],
                "rotation_rpy_deg": [float(roll), float(pitch), float(yaw0 + yaw)],
                "start_at": start_at,
                "scale": 1.0,
                "time_scale": time_scale,
            },
            "max_gap": self.take.max_gap,
        }


def _rotation(rpy: FloatArray) -> FloatArray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (the Placement convention)."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    out: FloatArray = rz @ ry @ rx
    return out


# --------------------------------------------------------------------------- running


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
        outcomes = _run_local(jobs, workers, progress, timeout_s)
    elif executor == "dask":
        outcomes = _run_dask(jobs, workers, scheduler, progress, timeout_s)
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
        return _run_local(list(jobs), workers, progress, timeout_s, fn)
    if executor == "dask":
        return _run_dask(list(jobs), workers, scheduler, progress, timeout_s, fn)
    raise ModelError(f"executor {executor!r}; expected 'local' or 'dask'")


def _run_local(
    jobs: list[Any],
    workers: int,
    progress: ProgressFn | None,
    timeout_s: float | None,
    fn: Callable[[Any], Any] | None = None,
) -> list[Any]:
    # Spawned, not forked: the caller may hold threads (a Dask client, a progress bar).
    context = multiprocessing.get_context("spawn")
    out = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(fn or run_job, job) for job in jobs]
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


def _run_dask(
    jobs: list[Any],
    workers: int,
    scheduler: str | None,
    progress: ProgressFn | None,
    timeout_s: float | None,
    fn: Callable[[Any], Any] | None = None,
) -> list[Any]:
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
    out: list[SampleOutcome] = []
    try:
        futures = client.map(fn or run_job, jobs, pure=False)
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


#: Per worker process: the base cells (by path) and one covering cache.
_BASES: dict[str, Cell] = {}
_CACHES: dict[int, Any] = {}


def run_job(job: _Job) -> SampleOutcome:
    """Simulate one variant (in a worker process); the base cell is loaded once per process."""
    from isocert.jobs.simulate import simulate_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.plan import RunPlan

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


# --------------------------------------------------------------------------- aggregate


def _neg(key: tuple[float, int, int, int]) -> tuple[float, ...]:
    return tuple(-float(x) for x in key)


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _stats(values: Sequence[float]) -> dict[str, Any]:
    """count, min, quantiles (inverted CDF), max, mean; non-finite values become None."""
    if not values:
        return {"count": 0}
    arr = np.asarray(values, dtype=float)
    out: dict[str, Any] = {"count": int(arr.size), "min": _finite_or_none(float(arr.min()))}
    for q in QUANTILES:
        out[f"p{round(q * 100)}"] = _finite_or_none(
            float(np.quantile(arr, q, method="inverted_cdf"))
        )
    out["max"] = _finite_or_none(float(arr.max()))
    out["mean"] = _finite_or_none(float(arr.mean())) if np.all(np.isfinite(arr)) else None
    return out


def _runs_at(result: StressResult, gamma: float) -> list[tuple[int, RunSummary]]:
    return [(o.index, r) for o in result.outcomes for r in o.runs if r.gamma == gamma]


def _aggregate(result: StressResult) -> dict[str, Any]:
    per_gamma = []
    for gamma in result.settings.gammas:
        runs = _runs_at(result, gamma)
        regions = []
        for k, rid in enumerate(result.regions):
            rs = [(i, r.regions[k]) for i, r in runs]
            ratios = [g.ratio for _, g in rs]
            worst_i, worst_g = max(rs, key=lambda x: (x[1].ratio, x[1].worst_energy_J, -x[0]))
            regions.append(
                {
                    "id": rid,
                    "e_max_J": worst_g.e_max_J,
                    "energy_ratio": _stats(ratios),
                    "worst_energy_J": _stats([g.worst_energy_J for _, g in rs]),
                    "samples_with_contact": sum(g.contacts > 0 for _, g in rs),
                    "samples_over_e_max": sum(not g.passed for _, g in rs),
                    "worst_sample": worst_i,
                }
            )
        cycle = [r.cycle_time_s for _, r in runs if r.cycle_time_s is not None]
        margins = [
            r.worst_safe_set_margin_m_s for _, r in runs if r.worst_safe_set_margin_m_s is not None
        ]
        per_gamma.append(
            {
                "gamma": gamma,
                "runs": len(runs),
                "regions": regions,
                "invariance": {
                    "samples_outside_safe_set": sum(r.steps_outside_safe_set > 0 for _, r in runs),
                    "steps_outside_safe_set": _counts([r.steps_outside_safe_set for _, r in runs]),
                    "worst_safe_set_margin_m_s": min(margins) if margins else None,
                    "steps_outside_covering": _counts([r.outside_covering_steps for _, r in runs]),
                },
                "infeasible_steps": _counts([r.infeasible_steps for _, r in runs]),
                "fallback_steps": _counts([r.fallback_steps for _, r in runs]),
                "contacts": _counts([r.contacts for _, r in runs]),
                "sustained_contacts": _counts([r.sustained_contacts for _, r in runs]),
                "cycle_time_s": _stats(cycle),
                "not_completed": sum(r.cycle_time_s is None for _, r in runs),
                "steps": _stats([float(r.steps) for _, r in runs]),
            }
        )
    kinds: dict[str, int] = {}
    for o in result.outcomes:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    return {
        "samples": len(result.outcomes),
        "kinds": dict(sorted(kinds.items())),
        "gammas": per_gamma,
    }


def _counts(values: Sequence[int]) -> dict[str, Any]:
    return {
        "total": int(sum(values)),
        "samples_with_any": int(sum(v > 0 for v in values)),
        "max_per_sample": int(max(values, default=0)),
    }


def _run_json(r: RunSummary, timings: bool) -> dict[str, Any]:
    out = {
        "gamma": r.gamma,
        "steps": r.steps,
        "regions": [
            {
                "id": g.id,
                "worst_energy_J": g.worst_energy_J,
                "e_max_J": g.e_max_J,
                "energy_ratio": _finite_or_none(g.ratio),
                "contacts": g.contacts,
                "max_contact_speed_m_s": g.max_contact_speed_m_s,
            }
            for g in r.regions
        ],
        "steps_outside_safe_set": r.steps_outside_safe_set,
        "worst_safe_set_margin_m_s": r.worst_safe_set_margin_m_s,
        "infeasible_steps": r.infeasible_steps,
        "fallback_steps": r.fallback_steps,
        "outside_covering_steps": r.outside_covering_steps,
        "contacts": r.contacts,
        "sustained_contacts": r.sustained_contacts,
        "cycle_time_s": r.cycle_time_s,
        "completed": r.completed,
        "active_steps": r.active_steps,
        "min_distance_m": r.min_distance_m,
    }
    if timings:
        out["wall_time_s"] = r.wall_s
    return out


def _strip_timing(run_json: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in run_json.items() if k != "wall_time_s"}


# --------------------------------------------------------------------------- output


def stress_junit(result: StressResult) -> bytes:
    """JUnit XML: testsuite "stress", one testcase per region (worst contact energy <= E_max
    over every sample and gamma) and one for forward invariance (no step outside S)."""
    root = ET.Element("testsuites", name="isocert stress")
    cases: list[tuple[str, str | None, str]] = []
    for k, rid in enumerate(result.regions):
        rows = [(o, r, r.regions[k]) for o in result.outcomes for r in o.runs]
        bad = [(o, r, g) for o, r, g in rows if not g.passed]
        o, r, g = max(rows, key=lambda x: (x[2].ratio, x[2].worst_energy_J, -x[0].index))
        text = (
            f"worst contact energy {g.worst_energy_J:.6g} J (E_max {g.e_max_J:.6g} J) in sample "
            f"{o.index} at gamma {r.gamma:g}; {len(bad)} of {len(rows)} runs over E_max"
        )
        cases.append((f"{rid}: worst contact energy <= E_max", text if bad else None, text))
    outside = [(o, r) for o in result.outcomes for r in o.runs if r.steps_outside_safe_set]
    total = sum(r.steps_outside_safe_set for _, r in outside)
    text = f"{len(outside)} runs with steps outside S ({total} steps)"
    if outside:
        o, r = max(outside, key=lambda x: (x[1].steps_outside_safe_set, -x[0].index))
        text += f"; most in sample {o.index} at gamma {r.gamma:g}"
    cases.append(("forward invariance: no step outside S", text if outside else None, text))
    failures = sum(f is not None for _, f, _ in cases)
    suite = ET.SubElement(
        root, "testsuite", name="stress", tests=str(len(cases)), failures=str(failures),
        errors="0", skipped="0", time="0",
    )  # fmt: skip
    props = ET.SubElement(suite, "properties")
    for key, value in (
        ("cell", result.cell),
        ("samples", str(len(result.outcomes))),
        ("seed", str(result.settings.seed)),
    ):
        ET.SubElement(props, "property", name=key, value=value)
    for name, failure, text in cases:
        case = ET.SubElement(
            suite, "testcase", classname="isocert.jobs.stress", name=name, time="0"
        )
        if failure is not None:
            ET.SubElement(case, "failure", message=failure, type="StressFailure").text = failure
        ET.SubElement(case, "system-out").text = text
    root.set("tests", str(len(cases)))
    root.set("failures", str(failures))
    ET.indent(root)
    data: bytes = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    return data


def write_stress(result: StressResult, out: Path, meta: dict[str, Any] | None = None) -> list[Path]:
    """Write ``stress.json``, ``junit.xml`` and ``worst/<index>.yaml`` under ``out``, each
    atomically; returns the paths written. ``meta`` is merged into the top of stress.json."""
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_json() | (meta or {})
    written = [
        atomic_write(out / "stress.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
    ]
    written.append(atomic_write(out / "junit.xml", stress_junit(result)))
    folder = out / "worst"
    folder.mkdir(exist_ok=True)
    for o in result.worst_cases():
        header = (
            f"# isocert stress: worst case, sample {o.index} of {len(result.outcomes)} "
            f"(stress seed {result.settings.seed}, {o.kind}, plant {result.settings.plant}).\n"
            f"# Replay: isocert simulate {folder.name}/{o.index}.yaml; the numbers are in "
            "stress.json (worst).\n"
        )
        text = header + yaml.safe_dump(o.cell, sort_keys=False, allow_unicode=True)
        written.append(atomic_write(folder / f"{o.index}.yaml", text))
    return written
