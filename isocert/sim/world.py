"""PyBullet world of a cell: the robot's collision geometry and the human regions as spheres.

The controller works on a point model (control-point spheres against region spheres). This
module measures what that model leaves out: the signed distance between ANY robot link's
collision geometry and each human sphere, from PyBullet's GJK/EPA (negative = penetration
depth). A geometric contact is a distance <= 0.

Two ways to execute the filter's joint accelerations (the cell's ``sim.mode``):

- ``kinematic``: ``loop.KinematicPlant`` (qdot += qddot dt, q += qdot dt), as in the paper;
  PyBullet only measures distances;
- ``dynamic``: PyBullet's joint velocity motors track qdot + qddot dt with at most the URDF
  effort, with gravity and the URDF inertias, one ``stepSimulation`` per control period.
  PyBullet also enforces the URDF position limits as hard stops. Where the motors cannot
  do what the filter asked (effort, hard stop), the plant records it (``DynamicPlant``).

The human spheres are kinematic: massless, moved every step to the TRUE human positions, and
excluded from collision response, so the robot passes through a person: a contact is
measured, not simulated, and the speed and energy the checks compute are those of the
unobstructed robot. Robot collision margins are set to zero so that distances are those of
the URDF shapes (Bullet's default 1 mm margin would make every distance 1 mm short).

Every PyBullet call names its ``physicsClientId``: worlds are independent and may coexist.
A world is not thread-safe. Units: SI (m, s, rad, N m; m and N for prismatic joints).

Repeated queries. A world keeps the rows of its distance queries (``closest_link_rows``)
until its robot next changes (a reset or simulation step through its methods, the only
PyBullet calls that move it). The same query (region, distances, sphere centre: the same
bits) while the robot has not changed returns the kept rows without asking PyBullet again:
PyBullet's answer depends only on the transforms of the robot's links and of the sphere
(each query runs a fresh collision algorithm), and those are the same. A sphere is not reset
to the centre it has. Code that moves the robot or a sphere through PyBullet directly must
call ``forget`` afterwards. ``DynamicPlant`` and ``make_plant``: ``world_plant``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError
from isocert.model.build import Cell
from isocert.model.robot import RobotModel
from isocert.sim.pybullet_quiet import pb
from isocert.sim.world_plant import _MODES as _MODES  # re-exported
from isocert.sim.world_plant import SATURATION_FRACTION, DynamicPlant, Mode, make_plant

__all__ = [
    "DEFAULT_MAX_DISTANCE_M",
    "DEFAULT_MOTOR_FORCE",
    "GRAVITY_M_S2",
    "SATURATION_FRACTION",
    "DynamicPlant",
    "JointState",
    "Mode",
    "PyBulletWorld",
    "make_plant",
]

FloatArray = NDArray[np.float64]

#: Distances beyond this are not resolved: ``distances`` reports this value instead [m].
DEFAULT_MAX_DISTANCE_M = 0.5
#: Motor force limit for joints whose URDF gives no positive effort [N m or N].
DEFAULT_MOTOR_FORCE = 500.0
GRAVITY_M_S2 = (0.0, 0.0, -9.81)
#: Constraint solver run to this residual, within this many iterations. PyBullet's default
#: (1e-7, 50) leaves ~1e-3 rad/s of motor velocity error per step on the UR5 and the Panda,
#: which the plant then integrates (its next target starts from the measured velocity) into
#: a joint drift of ~0.1 rad/s per second; at 1e-12 the error is ~3e-6 rad/s, at the same cost.
SOLVER_RESIDUAL = 1e-12
SOLVER_ITERATIONS = 500
#: Rows ``closest_link_rows`` keeps for one state of the robot (then it queries every time).
MEMO_LIMIT = 1 << 14
_IDENTITY = (0.0, 0.0, 0.0, 1.0)
_CENTRE = struct.Struct("3d")

#: One query's result: (nearest distance m, (L,) distances and (L, 3) normals as float64 bytes).
Rows = tuple[float, bytes, bytes]


def _frozen(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class JointState:
    """Actuated joints in ``RobotModel.joint_names`` order, each (n,).

    ``torque`` is the motor torque (N m, N for prismatic joints) applied during the last
    ``stepSimulation``; zero before the first one and after a reset.
    """

    q: FloatArray
    qdot: FloatArray
    torque: FloatArray


class PyBulletWorld:
    """One PyBullet DIRECT client with the robot (fixed base) and one sphere per region.

    Args:
        robot: the cell's robot; its URDF, base position, actuated joints (mapped to PyBullet
            joints by name) and locked joints (held at their positions) are used.
        radii_m: (R,) sphere radius r_h of each human region, m, > 0.
        dt: control period, s, > 0 (PyBullet's time step).
        gravity: gravity along -z in the dynamic simulation (distances do not depend on it).

    Raises:
        ModelError: bad radii or dt, a URDF PyBullet cannot load, or a joint of the robot
            model that the URDF loaded by PyBullet does not have.
    """

    def __init__(
        self, robot: RobotModel, radii_m: Sequence[float], *, dt: float, gravity: bool = True
    ) -> None:
        radii = np.asarray(radii_m, dtype=np.float64).reshape(-1)
        if not np.all(np.isfinite(radii)) or np.any(radii <= 0.0):
            raise ModelError(
                f"human sphere radii must be finite and > 0 m, got {radii.tolist()}; "
                f"give each region a positive radius"
            )
        if not (math.isfinite(dt) and dt > 0.0):
            raise ModelError(f"the time step dt must be finite and > 0 s, got {dt}")
        self._dt = float(dt)
        self._n = robot.n
        # The joint positions the world was last given or reached (None: unknown), so that
        # the per-step logger need not ask PyBullet for its joint states; as a list of
        # floats, which compares as np.array_equal does (NaN unequal) at a tenth of its cost.
        self._held_q: list[float] | None = None
        # rows of queries at the robot's current state, by (region, max, reach, centre bytes)
        self._memo: dict[tuple[int, float, float, bytes], Rows] = {}
        self._cid: int | None = int(pb.connect(pb.DIRECT))
        if self._cid < 0:
            self._cid = None
            raise ModelError("PyBullet could not open a DIRECT physics client")
        try:
            self._load(robot, radii, gravity)
        except BaseException:
            self.close()
            raise

    def _load(self, robot: RobotModel, radii: FloatArray, gravity: bool) -> None:
        cid = self.client_id
        pb.setGravity(*(GRAVITY_M_S2 if gravity else (0.0, 0.0, 0.0)), physicsClientId=cid)
        pb.setTimeStep(self._dt, physicsClientId=cid)
        pb.setPhysicsEngineParameter(
            numSolverIterations=SOLVER_ITERATIONS,
            solverResidualThreshold=SOLVER_RESIDUAL,
            physicsClientId=cid,
        )
        try:
            body = pb.loadURDF(
                str(robot.urdf_path),
                basePosition=robot.base_position.tolist(),
                useFixedBase=True,
                # the URDF inertias, not ones PyBullet would compute from collision shapes
                flags=pb.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
        except pb.error as exc:
            raise ModelError(f"PyBullet cannot load {robot.urdf_path}: {exc}") from None
        self._body = int(body)
        index: dict[str, int] = {}
        effort: dict[str, float] = {}
        links: list[str] = []
        for j in range(pb.getNumJoints(body, physicsClientId=cid)):
            info = pb.getJointInfo(body, j, physicsClientId=cid)
            name = info[1].decode("utf-8")
            links.append(info[12].decode("utf-8"))
            if info[2] in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC):
                index[name] = j
                effort[name] = float(info[10])
        base = pb.getBodyInfo(body, physicsClientId=cid)[0].decode("utf-8")
        self._link_names = (base, *links)  # link index -1 (the base), then 0..
        missing = [name for name in (*robot.joint_names, *robot.locked) if name not in index]
        if missing:
            raise ModelError(
                f"PyBullet loaded {robot.urdf_path} without the joints {missing} of the robot "
                f"model; its movable joints are {sorted(index)}"
            )
        self._joints = tuple(index[name] for name in robot.joint_names)
        self._joint_list = list(self._joints)
        self._zero_velocities = [[0.0] for _ in self._joints]
        force = np.array([effort[name] for name in robot.joint_names])
        force[~(np.isfinite(force) & (force > 0.0))] = DEFAULT_MOTOR_FORCE
        self._force = _frozen(force)
        self._locked = tuple((index[name], value) for name, value in robot.locked.items())
        locked_force = [effort[name] for name in robot.locked]
        locked_force = [
            f if math.isfinite(f) and f > 0.0 else DEFAULT_MOTOR_FORCE for f in locked_force
        ]
        for j, value in self._locked:
            pb.resetJointState(body, j, value, 0.0, physicsClientId=cid)
        if self._locked:  # brakes for the dynamic simulation; motor settings persist
            pb.setJointMotorControlArray(
                body,
                [j for j, _ in self._locked],
                pb.POSITION_CONTROL,
                targetPositions=[v for _, v in self._locked],
                targetVelocities=[0.0] * len(self._locked),
                forces=locked_force,
                physicsClientId=cid,
            )
        for link in range(-1, len(links)):
            pb.changeDynamics(
                body, link, collisionMargin=0.0, linearDamping=0.0, angularDamping=0.0,
                physicsClientId=cid,
            )  # fmt: skip
        spheres = []
        for r in radii:
            shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(r), physicsClientId=cid)
            sphere = pb.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=shape, physicsClientId=cid
            )
            # group 0 / mask 0: no collision response; getClosestPoints ignores the filter
            pb.setCollisionFilterGroupMask(sphere, -1, 0, 0, physicsClientId=cid)
            spheres.append(int(sphere))
        self._spheres = tuple(spheres)
        L = len(self._link_names)
        self._pack_d, self._pack_n = struct.Struct(f"{L}d"), struct.Struct(f"{3 * L}d")
        self._placed: list[bytes | None] = [None] * len(spheres)  # the centres' bits
        self.last_normals: FloatArray = _frozen(np.zeros((len(spheres), len(self._link_names), 3)))
        self.move_human(np.tile([0.0, 0.0, 1e3], (len(spheres), 1)))  # far until told

    @classmethod
    def from_cell(cls, cell: Cell, *, gravity: bool = True) -> PyBulletWorld:
        """The world of a loaded cell: its robot, its regions' radii, its control period."""
        return cls(
            cell.robot,
            [r.radius_m for r in cell.regions],
            dt=cell.spec.controller.dt,
            gravity=gravity,
        )

    # -- lifetime -------------------------------------------------------------

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._cid is not None:
            cid, self._cid = self._cid, None
            pb.disconnect(physicsClientId=cid)

    def __enter__(self) -> PyBulletWorld:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- attributes -----------------------------------------------------------

    @property
    def client_id(self) -> int:
        if self._cid is None:
            raise ModelError("this PyBulletWorld is closed; open a new one")
        return self._cid

    @property
    def body_id(self) -> int:
        return self._body

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def n(self) -> int:
        return self._n

    @property
    def n_regions(self) -> int:
        return len(self._spheres)

    @property
    def joint_indices(self) -> tuple[int, ...]:
        """(n,) PyBullet joint index of each actuated joint, in the robot model's order."""
        return self._joints

    @property
    def sphere_ids(self) -> tuple[int, ...]:
        return self._spheres

    @property
    def link_names(self) -> tuple[str, ...]:
        """Link names by PyBullet link index + 1 (the base link first)."""
        return self._link_names

    @property
    def motor_force(self) -> FloatArray:
        """(n,) N m (N): velocity-motor force limits, URDF effort or ``DEFAULT_MOTOR_FORCE``."""
        return self._force

    # -- state ----------------------------------------------------------------

    def _vector(self, x: ArrayLike, name: str) -> FloatArray:
        v = np.asarray(x, dtype=np.float64)
        if v.shape != (self._n,) or not np.all(np.isfinite(v)):
            raise ModelError(
                f"{name} must be {self._n} finite values (one per actuated joint), "
                f"got shape {v.shape}: {np.ravel(v).tolist()}"
            )
        return v

    def set_configuration(self, q: ArrayLike, qdot: ArrayLike | None = None) -> None:
        """Reset the actuated joints to q (n,) rad (m) and qdot (n,) rad/s (default 0)."""
        qv = self._vector(q, "q")
        qd = np.zeros(self._n) if qdot is None else self._vector(qdot, "qdot")
        self._held_q = None
        self._memo.clear()
        pb.resetJointStatesMultiDof(
            self._body,
            list(self._joints),
            targetValues=[[float(v)] for v in qv],
            targetVelocities=[[float(v)] for v in qd],
            physicsClientId=self.client_id,
        )
        self._held_q = qv.tolist()

    def set_configuration_unchecked(self, q: FloatArray) -> None:
        """``set_configuration(q)`` (qdot = 0) for a q (n,) rad the caller has checked."""
        self._reset_to(q.tolist())

    def hold(self, values: list[float]) -> None:
        """Bring the actuated joints to ``values`` (n floats, rad; qdot = 0) unless the
        world already holds them (``holds``): a reset would erase the velocities of the
        dynamic plant's joints. No checks (the caller checked n finite values); the world
        keeps the list: do not change it."""
        if values != self._held_q:
            self._reset_to(values)

    def _reset_to(self, values: list[float]) -> None:
        self._held_q = None
        self._memo.clear()
        pb.resetJointStatesMultiDof(
            self._body,
            self._joint_list,
            targetValues=[[v] for v in values],
            targetVelocities=self._zero_velocities,
            physicsClientId=self._cid,
        )
        self._held_q = values

    def forget(self) -> None:
        """Forget what the world knows of its state (held joints, sphere centres, remembered
        query rows); for code that moved the robot or a sphere through PyBullet directly."""
        self._held_q = None
        self._memo.clear()
        self._placed = [None] * len(self._spheres)

    def holds(self, q: FloatArray) -> bool:
        """True when the actuated joints are known to be at q (n,) rad: the world was last
        reset to q or stepped to it (what ``np.array_equal(state().q, q)`` says, without a
        PyBullet call)."""
        held = self._held_q
        return held is not None and q.ndim == 1 and q.tolist() == held

    def state(self) -> JointState:
        """The actuated joints' positions, velocities and last motor torques."""
        states = pb.getJointStates(self._body, self._joints, physicsClientId=self.client_id)
        a = np.array([(s[0], s[1], s[3]) for s in states], dtype=np.float64)  # (n, 3)
        return JointState(_frozen(a[:, 0].copy()), _frozen(a[:, 1].copy()), _frozen(a[:, 2]))

    def move_human(self, positions: ArrayLike) -> None:
        """Move the region spheres' centres to positions (R, 3) m, world frame."""
        p = np.asarray(positions, dtype=np.float64)
        if p.shape != (self.n_regions, 3) or not np.all(np.isfinite(p)):
            raise ModelError(
                f"human positions must be ({self.n_regions}, 3) finite values in m, "
                f"got shape {p.shape}"
            )
        self.client_id  # noqa: B018 (raises on a closed world)
        self.move_human_unchecked(p)

    def move_human_unchecked(self, positions: FloatArray) -> None:
        """``move_human`` without the checks, for a caller that checked all positions once."""
        for r, c in enumerate(positions.tolist()):
            self._place(r, c, _CENTRE.pack(*c))

    def _place(self, region: int, centre: list[float], bits: bytes) -> None:
        """Sphere ``region``'s centre to ``centre`` (3 floats, m; ``bits`` their float64
        bytes), unless it is there (the same bits: -0.0 is not 0.0 here)."""
        if bits != self._placed[region]:
            self._placed[region] = None
            pb.resetBasePositionAndOrientation(
                self._spheres[region], centre, _IDENTITY, physicsClientId=self._cid
            )
            self._placed[region] = bits

    def distances(self, max_distance: float = DEFAULT_MAX_DISTANCE_M) -> FloatArray:
        """(R,) m: per region, the minimum signed distance between any robot link's collision
        geometry and the region's sphere (negative = penetration depth); ``max_distance``
        where nothing is closer than that (a link without collision geometry never counts).
        """
        return _frozen(self.link_distances(max_distance).min(axis=1))

    def link_distances(self, max_distance: float = DEFAULT_MAX_DISTANCE_M) -> FloatArray:
        """(R, L) m: per region and robot link (``link_names`` order, the base first), the
        signed distance between that link's collision geometry and the region's sphere,
        ``max_distance`` where it is farther (or the link has no collision geometry)."""
        if not (math.isfinite(max_distance) and max_distance > 0.0):
            raise ModelError(f"max_distance must be finite and > 0 m, got {max_distance}")
        self.client_id  # noqa: B018 (raises on a closed world)
        out = np.empty((self.n_regions, len(self._link_names)))
        normals = np.empty((self.n_regions, len(self._link_names), 3))
        for r in range(self.n_regions):
            self.closest_links(r, max_distance, max_distance, out[r], normals[r])
        self.last_normals = _frozen(normals)
        return _frozen(out)

    def closest_links(
        self, region: int, max_distance: float, query_distance: float, out: FloatArray,
        normals: FloatArray,
    ) -> float:  # fmt: skip
        """Fill ``out`` (L,) m with the signed distance of every link to sphere ``region``
        at its current centre (``max_distance`` where farther) and ``normals`` (L, 3) with
        the contact normals (sphere toward link; 0 where farther), from one query out to
        ``query_distance`` (>= max_distance; ``closest_link_rows``). Returns the smallest
        distance found, ``query_distance`` if none: every link is at least that far. No
        argument checks (callers check once)."""
        bits = self._placed[region]
        if bits is None:  # forgotten: ask PyBullet where the sphere is
            pos = pb.getBasePositionAndOrientation(self._spheres[region], physicsClientId=self._cid)
            bits = self._placed[region] = _CENTRE.pack(*pos[0])
        centre = list(_CENTRE.unpack(bits))
        nearest, d, n = self.closest_link_rows(region, centre, max_distance, query_distance)
        out[:] = np.frombuffer(d)
        normals[:] = np.frombuffer(n).reshape(-1, 3)
        return nearest

    def closest_link_rows(
        self, region: int, centre: list[float], max_distance: float, query_distance: float
    ) -> Rows:
        """Sphere ``region`` at ``centre`` (3 floats, m): (the smallest distance found, m,
        ``query_distance`` if none; the (L,) distances of every link, m, ``max_distance``
        where farther; the (L, 3) contact normals, sphere toward link, 0 where farther), the
        two rows as float64 bytes in ``link_names`` order, from one PyBullet query out to
        ``query_distance`` (>= max_distance), or the rows of the same query at the robot's
        current state (module doc). Per link the first nearest point counts. No argument
        checks (callers check once)."""
        bits = _CENTRE.pack(*centre)
        key = (region, max_distance, query_distance, bits)
        memo = self._memo
        hit = memo.get(key)
        if hit is not None:
            return hit
        self._place(region, centre, bits)
        # each point: linkIndexA is field 3 (-1 = base), contactNormalOnB field 7 (from the
        # sphere toward the robot), contactDistance field 8
        points = pb.getClosestPoints(
            self._body, self._spheres[region], query_distance, physicsClientId=self._cid
        )
        nearest = query_distance
        best = [max_distance] * len(self._link_names)
        flat = [0.0] * (3 * len(best))
        for p in points:
            dist = p[8]
            if dist < nearest:
                nearest = dist
            col = p[3] + 1
            if dist < best[col]:
                best[col] = dist
                flat[3 * col : 3 * col + 3] = p[7]
        rows = (float(nearest), self._pack_d.pack(*best), self._pack_n.pack(*flat))
        if len(memo) < MEMO_LIMIT:
            memo[key] = rows
        return rows

    def drive(self, target_velocity: ArrayLike) -> JointState:
        """One ``stepSimulation`` with the actuated joints' velocity motors at target_velocity
        (n,) rad/s, each limited by ``motor_force``; locked joints are held by position motors
        (their URDF effort) at their locked positions.
        """
        target = self._vector(target_velocity, "target velocity")
        cid = self.client_id
        pb.setJointMotorControlArray(
            self._body,
            list(self._joints),
            pb.VELOCITY_CONTROL,
            targetVelocities=target.tolist(),
            forces=self._force.tolist(),
            physicsClientId=cid,
        )
        self._held_q = None
        self._memo.clear()
        pb.stepSimulation(physicsClientId=cid)
        after = self.state()
        self._held_q = after.q.tolist()
        return after
