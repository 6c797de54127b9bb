"""From a loaded cell to what a run needs: the task reference, the human motion, the filter.

Kept apart from ``isocert.model.build`` (which validates the cell) so that the analysis of limits
and coverings does not need a task or a human motion.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from isocert.errors import CellError, ModelError
from isocert.human import (
    HumanEstimate,
    HumanSamples,
    MotionSource,
    Placement,
    RecordedTake,
    estimate,
    linear_approach_retreat,
    map_segments,
    periodic,
    random_reaching,
    read_bvh,
    read_generic_csv,
    read_vicon_csv,
    samples,
    static,
)
from isocert.human.c3d import add_virtual_markers, read_c3d
from isocert.human.chains import (
    add_chain_segments,
    chain_offsets,
    read_segment_files,
    sphere_id,
)
from isocert.human.plausibility import ImplausibleTakeError
from isocert.human.recorded import UnknownSegmentError
from isocert.human.synthetic import REACHING_ACCELERATION_MPS2
from isocert.methods import Method, NotApplicableError, make_method
from isocert.model.build import Cell
from isocert.model.cell import (
    ApproachMotionSpec,
    BvhMotionSpec,
    C3dMotionSpec,
    CsvMotionSpec,
    PeriodicMotionSpec,
    RandomReachingSpec,
    StaticMotionSpec,
    ViconMotionSpec,
)
from isocert.model.cell_human import ChainSpec, region_chains
from isocert.safety.covering import CoveringCache
from isocert.safety.filter import FilterSettings, PairSpec, SafetyFilter
from isocert.safety.qp import make_backend
from isocert.sim.control import (
    Reference,
    cartesian_reference_from_joint,
    cartesian_trajectory,
    joint_trajectory,
)
from isocert.sim.loop import HumanTrack, RunSpec

FloatArray = NDArray[np.float64]


def task_frame_index(cell: Cell) -> tuple[tuple[int, ...], int]:
    """Frame ids for the kinematics (control points, then the task frame if it is not one)
    and the index of the task frame among them."""
    ids = [c.frame_id for c in cell.control_points]
    task = cell.spec.task
    frame = task.frame if task is not None and task.frame is not None else None
    if frame is None:
        return tuple(ids), 0
    names = [c.frame for c in cell.control_points]
    if frame in names:
        return tuple(ids), names.index(frame)
    try:
        ids.append(cell.robot.frame_id(frame))
    except ModelError as exc:
        raise CellError(str(cell.path), "task.frame", str(exc)) from None
    return tuple(ids), len(ids) - 1


def build_reference(cell: Cell, frame_ids: tuple[int, ...], task_point: int) -> Reference:
    """The task reference of the task frame (Cartesian; joint waypoints are mapped by FK)."""
    file, task = str(cell.path), cell.spec.task
    if task is None:
        raise CellError(file, "task", "a `task` section (waypoints and timing) to simulate")
    try:
        if task.waypoints is not None:
            return cartesian_trajectory(
                np.asarray(task.waypoints),
                durations=task.durations,
                speed=task.speed,
                acceleration=task.acceleration,
                profile=task.profile,
                cycles=task.cycles,
                dwell_s=task.dwell,
            )
        assert task.joint_waypoints is not None  # schema guarantees one of the two
        wp = np.asarray(task.joint_waypoints, dtype=float)
        if wp.ndim != 2 or wp.shape[1] != cell.robot.n:
            raise CellError(
                file, "task.joint_waypoints", f"waypoints of {cell.robot.n} joint values each"
            )
        traj = joint_trajectory(
            wp,
            durations=task.durations,
            speed=task.speed,
            acceleration=task.acceleration,
            profile=task.profile,
            cycles=task.cycles,
            dwell_s=task.dwell,
        )
        robot, fid = cell.robot, frame_ids[task_point]
        zeros = np.zeros(robot.n)

        def fk(q: FloatArray) -> FloatArray:
            return np.asarray(robot.point_kinematics(q, zeros, [fid]).position[0])

        def jac(q: FloatArray) -> FloatArray:
            return np.asarray(robot.point_kinematics(q, zeros, [fid]).jacobian[0])

        def drift(q: FloatArray, qd: FloatArray) -> FloatArray:
            return np.asarray(robot.point_kinematics(q, qd, [fid]).drift[0])

        return cartesian_reference_from_joint(traj, fk, jac, drift)
    except ModelError as exc:
        raise CellError(file, "task", str(exc)) from None


def motion_source(cell: Cell, seed: int) -> MotionSource:
    """The human motion source of the cell (one tracked point per region id)."""
    file, human = str(cell.path), cell.spec.human
    m = human.motion
    ids = [r.id for r in cell.regions]
    if m is None:
        raise CellError(file, "human.motion", "a `motion` section to simulate the person")
    base = cell.path.parent
    try:
        if isinstance(m, ViconMotionSpec | BvhMotionSpec | CsvMotionSpec | C3dMotionSpec):
            return _recorded(m, base, ids, region_chains(human))
        unknown = sorted(set(m.offsets) - set(ids))
        if unknown:
            raise CellError(
                file, "human.motion.offsets", f"region ids of the cell ({ids}); unknown {unknown}"
            )
        points = {i: m.offsets.get(i, [0.0, 0.0, 0.0]) for i in ids}
        for rid, (chain, count) in region_chains(human).items():  # rigid segments
            start, end = chain.along
            for k, offset in enumerate(chain_offsets(start, end, count)):  # type: ignore[arg-type]
                points[sphere_id(rid, k)] = list(offset)
        if isinstance(m, StaticMotionSpec):
            return static(m.position, points=points)
        if isinstance(m, ApproachMotionSpec):
            return linear_approach_retreat(
                m.start, m.end, t_start=m.t_start, t_move=m.t_move, t_hold=m.t_hold,
                repeat=m.repeat, t_pause=m.t_pause, points=points,
            )  # fmt: skip
        if isinstance(m, PeriodicMotionSpec):
            return periodic(m.center, m.amplitude, m.period, m.phase, points=points)
        if isinstance(m, RandomReachingSpec):
            return random_reaching(
                m.box_min, m.box_max, v_max=m.v_max, seed=seed if m.seed is None else m.seed,
                points=points, a_max=REACHING_ACCELERATION_MPS2 if m.a_max is None else m.a_max,
            )  # fmt: skip
    except (ImplausibleTakeError, UnknownSegmentError) as exc:
        raise CellError(file, f"human.motion.{exc.key}", str(exc)) from None
    except ModelError as exc:
        raise CellError(file, "human.motion", str(exc)) from None
    except CellError as exc:
        if exc.file == file:
            raise
        # an error in the motion file itself: say which key of which cell named it
        key = "human.motion.files" if getattr(m, "files", None) is not None else "human.motion.file"
        raise CellError(file, key, str(exc)) from None
    raise CellError(file, "human.motion.type", "a known motion type")  # unreachable by schema


RecordedSpec = ViconMotionSpec | BvhMotionSpec | CsvMotionSpec | C3dMotionSpec


def recorded_take(
    m: RecordedSpec, base: Path, chain_spheres: Mapping[str, tuple[ChainSpec, int]] | None = None
) -> tuple[RecordedTake, dict[str, str]]:
    """The take a recorded-motion section reads (file relative to ``base``), and its region
    id -> segment mapping (C3D marker lists become virtual markers named ``A+B``; a chain
    region of ``chain_spheres`` (``region_chains``) becomes one virtual segment per sphere,
    mapped from the sphere ids ``<id>.s<k>``)."""
    chain_spheres = chain_spheres or {}
    path = (base / (m.file or "")).resolve()
    mapping: dict[str, str]
    if isinstance(m, ViconMotionSpec):
        take = read_vicon_csv(path)
        mapping = {k: v for k, v in m.segments.items() if isinstance(v, str)}
    elif isinstance(m, BvhMotionSpec):
        if "up_axis" not in m.model_fields_set and m.placement.rotation_rpy_deg[:2] != [0, 0]:
            raise ModelError(
                "up_axis: BVH takes are now turned Z up by default (up_axis: y); this cell "
                "also rolls or pitches the take (placement.rotation_rpy_deg), as cells had to "
                "before: write `up_axis: z` to keep that meaning, or drop the roll"
            )
        take = read_bvh(
            path,
            unit=m.unit,
            euler=m.euler,
            rotation_order=m.rotation_order,
            up_axis=m.up_axis,
        )
        mapping = {k: v for k, v in m.segments.items() if isinstance(v, str)}
    elif isinstance(m, C3dMotionSpec):
        take = read_c3d(path, unit=m.unit)
        virtual = {
            "+".join(v): v for v in m.segments.values() if isinstance(v, list) and len(v) > 1
        }
        take = add_virtual_markers(take, virtual) if virtual else take
        mapping = {
            k: v if isinstance(v, str) else "+".join(v)
            for k, v in m.segments.items()
            if not isinstance(v, ChainSpec)
        }
    elif m.files is not None:  # one file per segment (KTH style)
        take = read_segment_files(
            {seg: (base / f).resolve() for seg, f in m.files.items()},
            columns=(m.position_columns[0], m.position_columns[1], m.position_columns[2]),
            time_column=m.time_column,
            rate_hz=m.rate_hz,
            unit=m.unit,
        )
        mapping = {k: v for k, v in (m.segments or {}).items() if isinstance(v, str)}
    else:
        columns = m.columns or {}
        cols = {k: (v[0], v[1], v[2]) for k, v in columns.items()}
        take = read_generic_csv(
            path, columns=cols, time_column=m.time_column, rate_hz=m.rate_hz, unit=m.unit
        )
        mapping = {k: k for k in columns}
    chains = {
        rid: (str(chain.along[0]), str(chain.along[1]), count)
        for rid, (chain, count) in chain_spheres.items()
    }
    if chains:  # a chain of spheres between two segments: one virtual segment per sphere
        take, spheres = add_chain_segments(take, chains)
        mapping = {k: v for k, v in mapping.items() if k not in chains} | spheres
    return take, mapping


def placement_of(m: RecordedSpec) -> Placement:
    """The :class:`Placement` of a recorded-motion section."""
    p = m.placement
    return Placement(
        offset=(p.offset[0], p.offset[1], p.offset[2]),
        rotation_rpy_deg=(p.rotation_rpy_deg[0], p.rotation_rpy_deg[1], p.rotation_rpy_deg[2]),
        start_at_s=p.start_at,
        delay_s=p.delay,
        scale=p.scale,
        time_scale=p.time_scale,
    )


def _recorded(
    m: RecordedSpec, base: Path, ids: list[str], chains: Mapping[str, tuple[ChainSpec, int]]
) -> MotionSource:
    take, mapping = recorded_take(m, base, chains)
    missing = sorted(set(ids) - set(mapping))
    if missing:
        raise ModelError(f"every region needs a tracked segment; no mapping for {missing}")
    ordered = {i: mapping[i] for i in ids}
    return map_segments(
        take, ordered, placement_of(m), max_gap_s=m.max_gap, beyond_end=m.beyond_end
    )


def human_motion(cell: Cell, duration_s: float, seed: int) -> tuple[HumanSamples, HumanEstimate]:
    """True samples at the control rate and the controller's estimate (camera + Kalman)."""
    dt = cell.spec.controller.dt
    source = motion_source(cell, seed)
    try:
        truth = samples(source, duration_s, dt)
        s = cell.spec.human.sensing
        seen = estimate(
            truth,
            rate_hz=s.rate_hz,
            noise_std_m=s.noise_std,
            latency_s=s.latency,
            seed=seed,
            max_acceleration=human_acceleration_bound(cell),
            max_speed=float(cell.spec.human.max_speed),
        )
    except ModelError as exc:
        raise CellError(str(cell.path), "human", str(exc)) from None
    return truth, seen


def human_acceleration_bound(cell: Cell) -> float:
    """The person's acceleration bound, m/s^2: ``human.max_acceleration`` where the cell has
    it, else ``isocert.human.estimate.DEFAULT_MAX_ACCELERATION``."""
    from isocert.human.estimate import DEFAULT_MAX_ACCELERATION

    value = getattr(cell.spec.human, "max_acceleration", None)
    return float(value) if value is not None else DEFAULT_MAX_ACCELERATION


def human_track(
    truth: HumanSamples, seen: HumanEstimate, order: list[str], *, bound: bool = True
) -> HumanTrack:
    """Arrays in the cell's region order; ``bound`` passes the estimate's prediction bound
    to the controller (``human.sensing.bound``)."""
    idx = [truth.names.index(i) for i in order]
    jdx = [seen.names.index(i) for i in order]
    widen = seen.position_bound[:, jdx] if bound and seen.position_bound is not None else None
    return HumanTrack(
        truth.position[:, idx],
        truth.velocity[:, idx],
        seen.position[:, jdx],
        seen.velocity[:, jdx],
        seen.acceleration[:, jdx],
        widen,
    )


def pair_spec(cell: Cell) -> PairSpec:
    """Every control point x every region, control points outer (as ``Cell.pair_names``)."""
    C, R = len(cell.control_points), len(cell.regions)
    point_index = np.repeat(np.arange(C), R)
    region_index = np.tile(np.arange(R), C)
    radius = np.array(
        [
            cell.control_points[c].radius_m + cell.regions[r].radius_m
            for c, r in zip(point_index, region_index, strict=True)
        ]
    )
    v_pfl = np.array([cell.regions[r].limits.v_pfl_m_s for r in region_index])
    margin = cell.spec.human.sensing.margin
    return PairSpec(point_index, region_index, radius + margin, v_pfl, radius)


def filter_settings(cell: Cell, gamma: float, *, enabled: bool) -> FilterSettings:
    s, c = cell.spec.safety, cell.spec.controller
    return FilterSettings(
        gamma=gamma,
        dt=c.dt,
        lam=c.regularization,
        braking=s.braking,
        v_star=s.v_star,
        kind=s.set,
        v_h_max=s.v_h_max,
        v_up=s.v_up,
        d_max=s.d_max,
        ellipses=s.ellipses,
        braking_accel=s.braking_accel,
        discrete_guard=s.discrete_guard,
        enabled=enabled,
    )


def make_filter(
    cell: Cell, gamma: float, *, enabled: bool, solver: str, cache: CoveringCache
) -> SafetyFilter:
    settings = filter_settings(cell, gamma, enabled=enabled)
    try:
        backend = make_backend(solver)
    except ModelError as exc:
        raise CellError("--solver", "", str(exc)) from None
    r = cell.robot
    return SafetyFilter(
        pair_spec(cell),
        cell.qdot_max,
        cell.qddot_max,
        r.q_lower,
        r.q_upper,
        backend,
        settings,
        cache,
    )


ProgressFn = Callable[[int], None]


def method_for(cell: Cell, name: str) -> Method:
    """The method ``name`` configured for ``cell``; CellError (key ``sim.methods``) if it
    cannot run on this cell."""
    try:
        return make_method(name, cell)
    except NotApplicableError as exc:
        raise CellError(str(cell.path), "sim.methods", str(exc)) from None


def run_spec(
    cell: Cell,
    method: str | Method,
    horizon_steps: int,
    *,
    reference: Reference | None = None,
    gamma: float | None = None,
) -> RunSpec:
    """The RunSpec of one run of ``cell`` (its robot, task reference, q0 and controller);
    ``method`` is a method object or a name of ``isocert.methods.METHODS``."""
    if isinstance(method, str):
        method = method_for(cell, method)
    frame_ids, task_point = task_frame_index(cell)
    if reference is None:
        reference = build_reference(cell, frame_ids, task_point)
    c = cell.spec.controller
    return RunSpec(
        method=method,
        robot=cell.robot,
        frame_ids=frame_ids,
        task_point=task_point,
        reference=reference,
        q0=cell.initial_q,
        dt=c.dt,
        kp=c.kp,
        kd=c.kd,
        horizon_steps=horizon_steps,
        gamma=gamma,
    )
