"""The run plan of a cell: everything a run needs, derived once and checked to agree.

``RunPlan.from_cell(cell)`` builds, once per cell, what ``simulate``, ``certify``, ``analyze``,
``stress``, ``compare`` and ``sensitivity`` used to rebuild from helpers each time: the frame ids
of the kinematics, the pairs, the control period, the filter settings, the covering cache, the
task reference and the nominal path sampled at the control period.

The agreements a run depends on are checked here, at construction, and a disagreement is a
``ModelError`` naming both values:

- one control period dt [s]: ``controller.dt`` of the cell = ``FilterSettings.dt`` = the
  ``RunSpec.dt`` of every run (``run_spec``) = the plant's dt (``check_plant``; the PyBullet
  world reads the same ``controller.dt`` in ``PyBulletWorld.from_cell``);
- ``cache.n == settings.ellipses``: the covering cache builds coverings of as many ellipses as
  the settings ask for (``SafetyFilter`` does not check it);
- the pairs: ``P = C x R`` (control points outer), every index in range.

``FilterPlan`` is the part without a task (``analyze`` of a cell that has none).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from isocert.errors import CellError, ModelError
from isocert.methods import Method
from isocert.model.build import Cell
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterSettings, PairSpec, SafetyFilter
from isocert.safety.qp import make_backend
from isocert.safety.safeset import SafeSetParams
from isocert.sim.control import Reference
from isocert.sim.loop import KinematicPlant, Plant, RunSpec
from isocert.sim.scenario import (
    build_reference,
    filter_settings,
    method_for,
    pair_spec,
    task_frame_index,
)
from isocert.sim.timing import waypoint_tolerance

FloatArray = NDArray[np.float64]

#: The default horizon of a run is this many times the task reference, plus DEFAULT_TAIL_S.
HORIZON_FACTOR = 2.0
#: [s] added to HORIZON_FACTOR x the task reference for the default horizon.
DEFAULT_TAIL_S = 2.0


def _same(what: str, a: float, b: float) -> None:
    """ModelError unless the two periods are the same number (exact: one source)."""
    if not (math.isfinite(a) and math.isfinite(b) and a == b):
        raise ModelError(f"run plan: {what} = {b!r} s disagrees with controller.dt = {a!r} s")


@dataclass(frozen=True)
class FilterPlan:
    """What the safety filter of a cell needs, without a task.

    Attributes:
        cell: the loaded cell the plan is of.
        frame_ids: frame ids of the kinematics (K,): the C control points, then the task
            frame if it is none of them (K = C or C + 1).
        task_point: index of the task frame in ``frame_ids``.
        pairs: the P = C x R pairs (control points outer, as ``Cell.pair_names``).
        dt: the control period [s] (``controller.dt``).
        settings: the filter settings at gamma = 1 1/s, enabled (``settings_for`` varies them).
        cache: the covering cache of every run of the plan (``cache.n == settings.ellipses``).
    """

    cell: Cell
    frame_ids: tuple[int, ...]
    task_point: int
    pairs: PairSpec
    dt: float
    settings: FilterSettings
    cache: CoveringCache

    def __post_init__(self) -> None:
        _same("FilterSettings.dt", self.cell.spec.controller.dt, self.settings.dt)
        _same("the plan's dt", self.cell.spec.controller.dt, self.dt)
        if self.cache.n != self.settings.ellipses:
            raise ModelError(
                f"run plan: the covering cache builds {self.cache.n} ellipses per covering, "
                f"safety.ellipses asks for {self.settings.ellipses}"
            )
        C, R = len(self.cell.control_points), len(self.cell.regions)
        P = len(self.pairs.radius)
        if P != C * R or len(self.cell.pair_names) != P:
            raise ModelError(f"run plan: {P} pairs for {C} control points x {R} regions")
        if not 0 <= self.task_point < len(self.frame_ids):
            raise ModelError(
                f"run plan: task point {self.task_point} outside {len(self.frame_ids)} frames"
            )

    @classmethod
    def from_cell(cls, cell: Cell, *, cache: CoveringCache | None = None) -> FilterPlan:
        """The filter plan of ``cell``; ``cache`` default: one backed by the disk store."""
        return _filter_plan(cell, cache)

    def settings_for(self, gamma: float, *, enabled: bool) -> FilterSettings:
        """The filter settings of one run: gamma [1/s], and whether the filter acts."""
        return dataclasses.replace(self.settings, gamma=float(gamma), enabled=enabled)

    def make_filter(self, gamma: float, *, enabled: bool, solver: str = "daqp") -> SafetyFilter:
        """A fresh ``SafetyFilter`` for one run (it is stateful), sharing the plan's cache.

        Raises:
            CellError: ``solver`` is not a QP back end (key ``--solver``).
        """
        try:
            backend = make_backend(solver)
        except ModelError as exc:
            raise CellError("--solver", "", str(exc)) from None
        cell = self.cell
        return SafetyFilter(
            self.pairs,
            cell.qdot_max,
            cell.qddot_max,
            cell.robot.q_lower,
            cell.robot.q_upper,
            backend,
            self.settings_for(gamma, enabled=enabled),
            self.cache,
        )

    def safe_set(self, pair: int, v_max: float, a_max: float) -> SafeSetParams:
        """The safe set of ``pair`` for bounds v_max [m/s], a_max [m/s^2] (eqs. 14-20) with
        the plan's settings (gamma does not enter S)."""
        from isocert.safety.bounds import safe_set_for

        return safe_set_for(self.settings, float(self.pairs.v_pfl[pair]), v_max, a_max)

    def kinematic_plant(self) -> KinematicPlant:
        """The ideal kinematic plant at the plan's dt."""
        return KinematicPlant(self.dt)

    def check_plant(self, plant: Plant) -> Plant:
        """``plant`` if its period (attribute ``dt``, where it has one) is the plan's dt."""
        dt = getattr(plant, "dt", None)
        if dt is not None:
            _same(f"the plant's dt ({type(plant).__name__})", self.dt, float(dt))
        return plant


@dataclass(frozen=True)
class RunPlan(FilterPlan):
    """A ``FilterPlan`` with the task: what every run of the cell shares.

    Attributes (besides ``FilterPlan``'s):
        reference: the task reference of the task frame (Cartesian, m).
        nominal_path: the reference sampled at t = 0, dt, ..., duration_s + dt (T, 3) m,
            read-only.
        targets: the reference at every segment end (S, 3) m, read-only (task progress).
    """

    reference: Reference
    nominal_path: FloatArray
    targets: FloatArray

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("nominal_path", "targets"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
                raise ModelError(f"run plan: {name} must be finite (T, 3) m, got {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_cell(cls, cell: Cell, *, cache: CoveringCache | None = None) -> RunPlan:
        """The run plan of ``cell`` (it needs a ``task``); ``cache`` default: one backed by
        the disk store (``isocert.store``).

        Raises:
            CellError: no task, a task frame the robot does not have, a bad task.
            ModelError: the agreements of the module docstring do not hold.
        """
        b = _filter_plan(cell, cache)
        reference = build_reference(cell, b.frame_ids, b.task_point)
        dt = b.dt
        nominal = reference.sample_many(np.arange(0.0, reference.duration_s + dt, dt))[0]
        targets = reference.sample_many(np.asarray(reference.segment_end_times))[0]
        return cls(
            b.cell, b.frame_ids, b.task_point, b.pairs, b.dt, b.settings, b.cache,
            reference, nominal, targets,
        )  # fmt: skip

    @property
    def default_horizon_s(self) -> float:
        """2 x the task reference + 2 s [s] (no method slower than the reference)."""
        return HORIZON_FACTOR * float(self.reference.duration_s) + DEFAULT_TAIL_S

    def horizon_s(self, methods: Iterable[Method]) -> float:
        """The horizon of every run [s]: ``sim.duration``, else 2 x the slowest planned
        reference of ``methods`` (never shorter than the task reference) + 2 s."""
        return run_horizon_s(self.cell, self.reference, methods)

    def method(self, name: str) -> Method:
        """The method ``name`` configured for the cell (CellError on ``sim.methods`` if it
        cannot run here)."""
        return method_for(self.cell, name)

    def run_spec(
        self, method: str | Method, horizon_steps: int, *, gamma: float | None = None
    ) -> RunSpec:
        """The ``RunSpec`` of one run: the plan's robot, frames, reference, q0 and dt."""
        if isinstance(method, str):
            method = self.method(method)
        c = self.cell.spec.controller
        spec = RunSpec(
            method=method,
            robot=self.cell.robot,
            frame_ids=self.frame_ids,
            task_point=self.task_point,
            reference=self.reference,
            q0=self.cell.initial_q,
            dt=self.dt,
            kp=c.kp,
            kd=c.kd,
            horizon_steps=horizon_steps,
            gamma=gamma,
            targets=self.targets,
            waypoint_tolerance_m=waypoint_tolerance(self.targets),
        )
        _same("RunSpec.dt", self.dt, spec.dt)
        return spec


def run_horizon_s(cell: Cell, reference: Reference, methods: Iterable[Method]) -> float:
    """The default horizon of every run [s]: ``sim.duration``, else 2 x the slowest planned
    reference of ``methods`` (never shorter than ``reference``) + 2 s. A function of its own
    for ``preflight``, which checks the step budget before any plan samples the reference."""
    if cell.spec.sim.duration is not None:
        return float(cell.spec.sim.duration)
    slowest = max((m.planned_duration_s(reference) for m in methods), default=0.0)
    return HORIZON_FACTOR * max(slowest, float(reference.duration_s)) + DEFAULT_TAIL_S


def _filter_plan(cell: Cell, cache: CoveringCache | None) -> FilterPlan:
    frame_ids, task_point = task_frame_index(cell)
    settings = filter_settings(cell, 1.0, enabled=True)
    cache = cache if cache is not None else CoveringCache(settings.ellipses)
    dt = float(cell.spec.controller.dt)
    return FilterPlan(cell, frame_ids, task_point, pair_spec(cell), dt, settings, cache)
