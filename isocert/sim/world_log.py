"""Geometric distances of a run: the PyBullet logging hook, its series, and a run in a world.

Per step the hook measures, for every human region, the signed distance of every robot link's
collision geometry to the region's sphere (``PyBulletWorld.closest_links``) at the executed
configuration and the TRUE human position, and stores it in preallocated (T, R, L) arrays.

Broad phase (conservative: it never changes a logged number). A query of a region that was
beyond ``max_distance`` at its last query reaches ``max_distance + BROAD_PHASE_REACH_M``
(others reach ``max_distance``: no bound could skip them next step) and so learns the true
distance d_0 of the region to the robot, or that it is at least that reach. Between queries
the geometry moves by at most ``lever_arms @ |q - q_0|`` (``lever_arms(world)``: a
Lipschitz bound over every configuration) and the sphere's centre by |c - c_0|, so

    d >= d_0 - lever_arms @ |q - q_0| - |c - c_0|.

While that lower bound exceeds ``max_distance + BROAD_PHASE_MARGIN_M`` no link can be within
``max_distance``, the query would return nothing, and the row is filled with
``max_distance`` (and zero normals) without asking PyBullet: exactly what the query would
give. The margin covers GJK's rounding. A contact (d <= 0) is never skipped: it would need a
lower bound above 0.5 m. Without a bound (a prismatic joint; locked joints in the dynamic
simulation, whose position motors let them sag) every step is queried.

Per step the hook resets the robot only to a configuration the world does not hold, moves
only the spheres it queries, and takes each region's rows from
``PyBulletWorld.closest_link_rows``, which answers a query it already made at the robot's
current state (the same sphere centre, bit for bit) from the rows it kept: on the paper
cell, SSM holds the robot still while the periodic arm passes the same centres again.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError
from isocert.model.build import Cell
from isocert.safety.filter import SafetyFilter
from isocert.sim.loop import (
    GEOM_SERIES_PREFIX,
    LINK_NORMAL_PREFIX,
    LINK_SERIES_PREFIX,
    HumanTrack,
    Plant,
    RunLog,
    RunSpec,
    run,
)
from isocert.sim.pybullet_quiet import pb
from isocert.sim.world import (
    _MODES,
    DEFAULT_MAX_DISTANCE_M,
    DynamicPlant,
    PyBulletWorld,
    _frozen,
    make_plant,
)

__all__ = [
    "BROAD_PHASE_MARGIN_M",
    "BROAD_PHASE_REACH_M",
    "PyBulletSession",
    "WorldLogger",
    "geometric_extra",
    "lever_arms",
    "open_session",
    "run_in_pybullet",
    "world_logger",
]

FloatArray = NDArray[np.float64]
OnStep = Callable[[int, FloatArray], None]

#: How far past ``max_distance`` a query looks, so that the broad phase can skip later ones [m].
BROAD_PHASE_REACH_M = 0.25
#: Slack on the broad phase's bound for the rounding of PyBullet's GJK distances [m].
BROAD_PHASE_MARGIN_M = 1e-3


class WorldLogger:
    """The ``on_step(k, q)`` hook of ``world_logger`` with its broad phase (module doc).

    ``queries`` and ``skipped`` count region queries made and skipped (a query the world
    answers from its remembered rows, ``PyBulletWorld.closest_link_rows``, counts as made).
    Rows are written through byte views of ``series`` and ``normals`` (C-contiguous)."""

    def __init__(
        self,
        world: PyBulletWorld,
        positions: FloatArray,
        max_distance: float,
        normals: FloatArray | None,
        broad_phase: bool,
    ) -> None:
        self.world, self.positions, self.max_distance = world, positions, max_distance
        T, R, L = positions.shape[0], world.n_regions, len(world.link_names)
        self.series = np.full((T, R, L), np.nan)
        self.normals = normals
        self._T, self._shape = T, (world.n,)
        self._series_bytes = self.series.data.cast("B")
        self._normal_bytes = None if normals is None else normals.data.cast("B")
        self._row, self._normal_row = 8 * L, 24 * L  # bytes per region
        self._far = struct.pack(f"{R * L}d", *([max_distance] * (R * L)))  # a skipped step
        self._zeros = bytes(24 * R * L)
        self.lever = lever_arms(world) if broad_phase else None
        self.query_distance = max_distance + (
            BROAD_PHASE_REACH_M if self.lever is not None else 0.0
        )
        self._threshold = max_distance + BROAD_PHASE_MARGIN_M
        self._q0 = np.zeros((R, world.n))
        self._c0 = np.zeros((R, 3))
        self._d0 = np.full(R, -math.inf)  # no query yet: never skip
        self._d0_list = [math.inf] * R  # unknown: the first query reaches farther
        self.queries = 0
        self.skipped = 0

    def __call__(self, k: int, q: FloatArray) -> None:
        T = self._T
        if not 0 <= k < T:
            raise ModelError(f"step {k} is outside the {T} steps of human motion given")
        q = np.asarray(q, dtype=np.float64)
        values = q.tolist()
        if q.shape != self._shape or not math.isfinite(sum(values)):
            raise ModelError(f"q must be {self.world.n} finite joint positions, got {values}")
        lever, d0, threshold = self.lever, self._d0_list, self._threshold
        R = len(d0)
        skip: list[bool] | None = None
        # the bound can only skip a region last seen beyond the threshold
        if lever is not None and max(d0) > threshold:
            centres = self.positions[k]
            moved = np.abs(q - self._q0) @ lever  # (R,) m of robot motion since each query
            shift = np.sqrt(((centres - self._c0) ** 2).sum(axis=1))
            skip = ((self._d0 - moved - shift) > threshold).tolist()
            if all(skip):
                self._write_far(k, 0, R)
                self.skipped += R
                return
        world, max_distance = self.world, self.max_distance
        world.hold(values)
        series, normals = self._series_bytes, self._normal_bytes
        dn, nn = self._row, self._normal_row
        at, nat = k * R * dn, k * R * nn
        for r, centre in enumerate(self.positions[k].tolist()):
            if skip is not None and skip[r]:
                self._write_far(k, r, r + 1)
                self.skipped += 1
            else:
                # Only a region seen beyond max_distance last time is asked farther out: for
                # a near one, no bound could skip the next step anyway.
                reach = self.query_distance if d0[r] >= max_distance else max_distance
                nearest, d, n = world.closest_link_rows(r, centre, max_distance, reach)
                series[at : at + dn] = d
                if normals is not None:
                    normals[nat : nat + nn] = n
                d0[r] = nearest
                if nearest > threshold:  # a bound may skip it later (else never: module doc)
                    self._d0[r] = nearest
                    self._q0[r] = q
                    self._c0[r] = centre
                else:
                    self._d0[r] = -math.inf
                self.queries += 1
            at += dn
            nat += nn

    def _write_far(self, k: int, first: int, stop: int) -> None:
        """Rows of regions first..stop-1 at step k: ``max_distance``, zero normals."""
        R, dn, nn = len(self._d0_list), self._row, self._normal_row
        a, b = (k * R + first) * dn, (k * R + stop) * dn
        self._series_bytes[a:b] = self._far[: b - a]
        if self._normal_bytes is not None:
            a, b = (k * R + first) * nn, (k * R + stop) * nn
            self._normal_bytes[a:b] = self._zeros[: b - a]


def world_logger(
    world: PyBulletWorld,
    human_true_positions: ArrayLike,
    *,
    max_distance: float = DEFAULT_MAX_DISTANCE_M,
    normals: FloatArray | None = None,
    broad_phase: bool = True,
) -> tuple[OnStep, FloatArray]:
    """An ``on_step(k, q)`` hook for ``loop.run`` and the (T, R, L) array it fills, m;
    ``normals`` (T, R, L, 3), if given, receives the contact normals (sphere toward link).

    At step k it brings the robot to q (unless the world already holds q, as with the
    dynamic plant, whose velocities a reset would erase), moves the spheres to the TRUE
    positions ``human_true_positions[k]`` ((T, R, 3) m) and stores the distances of every
    robot link (the base first) in row k; ``broad_phase`` skips the queries of regions that
    provably have no link within ``max_distance`` (module doc; the rows are the same).
    Rows of steps not (yet) run are NaN: read the rows with ``geometric_extra``.
    """
    positions = np.asarray(human_true_positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[1:] != (world.n_regions, 3):
        raise ModelError(
            f"human positions must have shape (T, {world.n_regions}, 3) m, got {positions.shape}"
        )
    if not np.all(np.isfinite(positions)):
        raise ModelError("human positions must be finite (m)")
    if not (math.isfinite(max_distance) and max_distance > 0.0):
        raise ModelError(f"max_distance must be finite and > 0 m, got {max_distance}")
    L = len(world.link_names)
    if normals is not None and not (
        isinstance(normals, np.ndarray)
        and normals.shape == (positions.shape[0], world.n_regions, L, 3)
        and normals.dtype == np.float64
        and normals.flags.c_contiguous
        and normals.flags.writeable
    ):
        raise ModelError(
            f"normals must be a writable C-contiguous float64 array of shape "
            f"({positions.shape[0]}, {world.n_regions}, {L}, 3), got "
            f"{getattr(normals, 'shape', type(normals).__name__)}"
        )
    logger = WorldLogger(world, positions, float(max_distance), normals, broad_phase)
    return logger, logger.series


def geometric_extra(
    series: FloatArray,
    region_ids: Sequence[str],
    steps: int,
    link_names: Sequence[str] | None = None,
    max_distance: float = DEFAULT_MAX_DISTANCE_M,
) -> dict[str, FloatArray]:
    """Series of the first ``steps`` rows of a (T, R, L) array of ``world_logger``:

    - ``geom_d.<region id>`` (steps,) m: the minimum over every link;
    - ``geom_link_d.<region id>@<link>`` (steps,) m: one per link that came closer than
      ``max_distance`` to the region during those steps (the contact checks name the link).

    ModelError if one of those rows was never logged."""
    if series.ndim == 2:
        series = series[:, :, None]
    if series.ndim != 3 or series.shape[1] != len(region_ids) or not 0 <= steps <= len(series):
        raise ModelError(
            f"a ({steps}+, {len(region_ids)}, links) distance series is needed for regions "
            f"{list(region_ids)}, got shape {series.shape}"
        )
    links = list(link_names or [f"link{i}" for i in range(series.shape[2])])
    if len(links) != series.shape[2]:
        raise ModelError(f"{series.shape[2]} links in the distance series, {len(links)} names")
    head = series[:steps]
    missing = np.flatnonzero(np.isnan(head).any(axis=(1, 2)))
    if missing.size:
        raise ModelError(
            f"geometric distances were not logged at {missing.size} of {steps} steps "
            f"(first: step {int(missing[0])}); pass the hook to loop.run as on_step"
        )
    out = {
        f"{GEOM_SERIES_PREFIX}{rid}": _frozen(head[:, r].min(axis=1))
        for r, rid in enumerate(region_ids)
    }
    for r, rid in enumerate(region_ids):
        for i, link in enumerate(links):
            s = head[:, r, i]
            if s.size and float(s.min()) < max_distance:
                out[f"{LINK_SERIES_PREFIX}{rid}@{link}"] = _frozen(s.copy())
    return out


@dataclass
class PyBulletSession:
    """A world, its plant and its logging hook for one run; close it (or use ``with``)."""

    world: PyBulletWorld
    plant: Plant
    on_step: OnStep
    distances: FloatArray  # (T, R, L) m, filled by on_step
    region_ids: tuple[str, ...]
    max_distance: float = DEFAULT_MAX_DISTANCE_M
    normals: FloatArray | None = None  # (T, R, L, 3), filled by on_step
    _closed: bool = field(default=False, repr=False)

    def extra(self, steps: int) -> dict[str, FloatArray]:
        """Series for ``RunLog.extra``, each (steps,): ``geom_d.<region id>`` and
        ``geom_link_d.<region id>@<link>`` (m, see ``geometric_extra``) and, with
        the dynamic plant, ``dyn.saturated`` (1 where a motor hit its force limit during the
        step to k + 1) and ``dyn.tracking_error_rad_s`` (max |qdot - target| after it)."""
        out = geometric_extra(
            self.distances, self.region_ids, steps, self.world.link_names, self.max_distance
        )
        normals = self.normals
        if normals is not None:
            for r, rid in enumerate(self.region_ids):
                for i, link in enumerate(self.world.link_names):
                    if f"{LINK_SERIES_PREFIX}{rid}@{link}" not in out:
                        continue
                    for c, axis in enumerate("xyz"):
                        out[f"{LINK_NORMAL_PREFIX}{rid}@{link}.{axis}"] = _frozen(
                            normals[:steps, r, i, c].copy()
                        )
        if isinstance(self.plant, DynamicPlant):
            for key, values in (
                ("dyn.saturated", [float(s) for s in self.plant.saturated]),
                ("dyn.tracking_error_rad_s", self.plant.tracking_error),
            ):
                a = np.zeros(steps)  # the last step may end the run before a plant step
                m = min(steps, len(values))
                a[:m] = values[:m]
                out[key] = _frozen(a)
        return out

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> PyBulletSession:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_session(
    cell: Cell,
    human_true_positions: ArrayLike,
    *,
    mode: str | None = None,
    max_distance: float = DEFAULT_MAX_DISTANCE_M,
    broad_phase: bool = True,
) -> PyBulletSession:
    """A fresh world of ``cell`` with the plant of ``mode`` (default: the cell's
    ``sim.mode``) and a hook logging distances to ``human_true_positions`` (T, R, 3) m,
    regions in the cell's order. The broad phase (module doc) is off in the dynamic
    simulation of a robot with locked joints (their position motors let them move)."""
    mode = cell.spec.sim.mode if mode is None else mode
    if mode not in _MODES:
        raise ModelError(f"sim.mode must be one of {list(_MODES)}, got {mode!r}")
    world = PyBulletWorld.from_cell(cell, gravity=mode == "dynamic")
    try:
        T = np.asarray(human_true_positions).shape[0]
        normals = np.zeros((T, world.n_regions, len(world.link_names), 3))
        rigid = mode == "kinematic" or not cell.robot.locked
        on_step, series = world_logger(
            world, human_true_positions, max_distance=max_distance, normals=normals,
            broad_phase=broad_phase and rigid,
        )  # fmt: skip
        return PyBulletSession(
            world,
            make_plant(world, mode),
            on_step,
            series,
            tuple(r.id for r in cell.regions),
            max_distance,
            normals,
        )
    except BaseException:
        world.close()
        raise


def run_in_pybullet(
    spec: RunSpec,
    safety: SafetyFilter,
    human: HumanTrack,
    cell: Cell,
    *,
    mode: str | None = None,
    max_distance: float = DEFAULT_MAX_DISTANCE_M,
    progress: Callable[[int], None] | None = None,
) -> RunLog:
    """``loop.run`` in a fresh PyBullet world of ``cell``; the returned log's ``extra``
    holds the series of ``PyBulletSession.extra`` (``geom_d.<region id>`` and so on)."""
    with open_session(cell, human.true_position, mode=mode, max_distance=max_distance) as s:
        log = run(spec, safety, human, s.plant, on_step=s.on_step, progress=progress)
        log.extra.update(s.extra(log.steps))
    return log


def lever_arms(world: PyBulletWorld) -> FloatArray | None:
    """(n,) m: per actuated joint j of ``world``'s robot (an upper bound on the distance from
    the joint's axis to any point of the collision geometry it moves, in every
    configuration), max over the links l it moves of (the lengths of the
    rigid links between j's frame and l's frame, summed) + (the farthest corner of l's
    collision AABB from l's frame). With revolute and fixed joints the distance between a
    link frame and its parent's is constant (a revolute joint turns about an axis through
    its child's frame), and a link's geometry is rigid in its frame, so this bounds the
    distance from j's axis to every point j moves in every configuration; a point's
    displacement under dq is then at most sum_j lever_j |dq_j|. None with a prismatic
    joint. Measured at the world's current configuration (the bound does not depend on it)."""
    body, cid, joints = world.body_id, world.client_id, world.joint_indices
    count = pb.getNumJoints(body, physicsClientId=cid)
    parent, origin, extent = [], [], []
    for link in range(count):
        info = pb.getJointInfo(body, link, physicsClientId=cid)
        if info[2] not in (pb.JOINT_REVOLUTE, pb.JOINT_FIXED):
            return None
        parent.append(int(info[16]))
        state = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)
        o = np.array(state[4], dtype=np.float64)
        lo, hi = (
            np.array(c, dtype=np.float64) for c in pb.getAABB(body, link, physicsClientId=cid)
        )
        corners = np.array(
            [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
        )
        origin.append(o)
        extent.append(float(np.linalg.norm(corners - o, axis=1).max()))
    lever = np.zeros(len(joints))
    for i, j in enumerate(joints):
        for link in range(count):
            reach, k = extent[link], link
            while k != j and k >= 0:  # walk up to j, summing rigid link lengths
                reach += (
                    float(np.linalg.norm(origin[k] - origin[parent[k]])) if parent[k] >= 0 else 0.0
                )
                k = parent[k]
            if k == j:
                lever[i] = max(lever[i], reach)
    if not np.all(np.isfinite(lever)):
        return None
    return _frozen(lever)
