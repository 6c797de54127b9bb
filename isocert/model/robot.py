"""Pinocchio model of a fixed-base arm: control-point kinematics, masses and limits.

Units: SI throughout (m, s, kg, rad; prismatic joints in m and m/s). The world
frame is the URDF root frame shifted by ``base_position`` (translation only).

Joint vectors ``q``, ``qdot`` have shape ``(n,)`` and follow ``joint_names``.
Continuous URDF joints are loaded as revolute joints with one angle each (no
limits), so every actuated joint has exactly one coordinate.

A ``RobotModel`` owns one ``pinocchio.Data`` work area: it is not thread-safe;
give each thread its own instance. The URDF file is read by ``isocert.model.robot_urdf``.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError
from isocert.model.robot_urdf import (
    PYBULLET_DATA_PREFIX,
    _close_matches,
    reduced_model,
    resolve_urdf_path,
)

__all__ = ["PYBULLET_DATA_PREFIX", "PointKinematics", "RobotModel", "resolve_urdf_path"]

FloatArray = NDArray[np.float64]

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# Pinocchio's functions of the per-step kinematics, looked up once.
_forward = pin.forwardKinematics
_joint_jacobians = pin.computeJointJacobians
_placement = pin.updateFramePlacement
_frame_jacobian = pin.getFrameJacobian
_classical_acceleration = pin.getFrameClassicalAcceleration
# effective_mass refuses directions whose inverse effective mass is below this
# fraction of the largest one: the frame cannot move along them (singular).
SINGULAR_DIRECTION_RATIO = 1e-9


def _frozen(a: FloatArray) -> FloatArray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class PointKinematics:
    """Translational kinematics of k frame origins at one state (q, qdot), world frame.

    Attributes:
        position: (k, 3) m, frame origins.
        velocity: (k, 3) m/s, J qdot.
        jacobian: (k, 3, n) m/rad (m/m for prismatic joints), translational Jacobians
            with world-aligned axes.
        drift: (k, 3) m/s^2, Jdot qdot: the classical acceleration of each origin at
            qddot = 0 (centripetal and Coriolis terms, omega x v included), so that
            the origin's acceleration is ``drift + jacobian @ qddot``.
    """

    position: FloatArray
    velocity: FloatArray
    jacobian: FloatArray
    drift: FloatArray


class RobotModel:
    """Kinematics and inertia of a fixed-base arm from a URDF (Pinocchio).

    Attributes (read-only):
        n: number of actuated joints.
        joint_names: (n,) actuated joints, the order of q and qdot.
        q_lower, q_upper: (n,) rad (m for prismatic), -inf/+inf where the URDF gives none.
        urdf_velocity_limit: (n,) rad/s (m/s), inf where the URDF gives none.
        moving_mass_kg: sum of the masses of all links that move with some actuated
            joint (links behind a locked joint downstream of an actuated one count).
        locked: movable URDF joints that are not actuated, with their fixed positions.
        frame_names: every Pinocchio frame (links, joints, fixed frames), index = frame id.
        base_position: (3,) m, where the URDF root sits in the world.
        urdf_path: the URDF file loaded.
    """

    def __init__(
        self,
        model: Any,
        *,
        urdf_path: Path,
        joint_names: tuple[str, ...],
        to_pin: NDArray[np.intp] | None,
        q_lower: FloatArray,
        q_upper: FloatArray,
        velocity_limit: FloatArray,
        locked: Mapping[str, float],
        base_position: FloatArray,
    ) -> None:
        """Use ``RobotModel.from_urdf``; this wraps an already reduced Pinocchio model."""
        self._model = model
        self._data = model.createData()
        self._urdf_path = urdf_path
        self._joint_names = joint_names
        self._n = int(model.nv)
        # to_pin[i] = Pinocchio velocity index of joint_names[i]; None when identical.
        self._to_pin = to_pin
        self._from_pin = None if to_pin is None else np.argsort(to_pin)
        self._q_lower = _frozen(q_lower.copy())
        self._q_upper = _frozen(q_upper.copy())
        self._velocity_limit = _frozen(velocity_limit.copy())
        self._locked = MappingProxyType(dict(locked))
        self._base_position = _frozen(base_position.copy())
        self._frame_names = tuple(str(f.name) for f in model.frames)
        self._moving_mass = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))
        self._zero = np.zeros(self._n)
        self._checked_ids: Sequence[int] | None = None

    @classmethod
    def from_urdf(
        cls,
        urdf: Path,
        *,
        joints: Sequence[str] | None = None,
        locked: Mapping[str, float] | None = None,
        base_position: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> RobotModel:
        """Load the kinematic and inertial model of a URDF (no meshes are read).

        Args:
            urdf: path of the URDF file.
            joints: actuated joints in the order of q; None = every movable joint
                (revolute, continuous, prismatic) in kinematic-tree order.
            locked: positions (rad or m) of movable joints that are not actuated;
                unlisted ones are locked at 0.
            base_position: (3,) m, position of the URDF root in the world.

        Raises:
            ModelError: unreadable URDF, unknown or duplicate joint names, a
                locked position outside its limits, or a multi-DoF joint.
        """
        r = reduced_model(urdf, joints=joints, locked=locked, base_position=base_position)
        return cls(
            r.model,
            urdf_path=r.urdf_path,
            joint_names=r.joint_names,
            to_pin=r.to_pin,
            q_lower=r.q_lower,
            q_upper=r.q_upper,
            velocity_limit=r.velocity_limit,
            locked=r.locked,
            base_position=r.base_position,
        )

    # -- read-only attributes -------------------------------------------------

    @property
    def n(self) -> int:
        return self._n

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def q_lower(self) -> FloatArray:
        return self._q_lower

    @property
    def q_upper(self) -> FloatArray:
        return self._q_upper

    @property
    def urdf_velocity_limit(self) -> FloatArray:
        return self._velocity_limit

    @property
    def moving_mass_kg(self) -> float:
        return self._moving_mass

    @property
    def locked(self) -> Mapping[str, float]:
        return self._locked

    @property
    def frame_names(self) -> tuple[str, ...]:
        return self._frame_names

    @property
    def base_position(self) -> FloatArray:
        return self._base_position

    @property
    def urdf_path(self) -> Path:
        return self._urdf_path

    @property
    def pin_model(self) -> Any:
        """The reduced, base-shifted ``pinocchio.Model`` (joint order may differ from q's)."""
        return self._model

    # -- lookups --------------------------------------------------------------

    def add_point_frame(self, name: str, parent: str, offset: Sequence[float]) -> int:
        """Add a frame ``name`` at ``offset`` (3,) m in the frame ``parent`` (same orientation);
        returns its id. For control points along a link (a forearm is long: its frame origin
        alone does not describe where it can touch a person)."""
        if self._model.existFrame(name):
            raise ModelError(f"{self._urdf_path}: a frame named {name!r} exists already")
        pid = self.frame_id(parent)
        xyz = np.asarray(offset, dtype=np.float64)
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise ModelError(f"offset must be 3 finite numbers in m, got {list(np.ravel(xyz))}")
        parent_frame = self._model.frames[pid]
        placement = parent_frame.placement * pin.SE3(np.eye(3), xyz)
        frame = pin.Frame(name, parent_frame.parentJoint, pid, placement, pin.FrameType.OP_FRAME)
        fid = int(self._model.addFrame(frame, False))
        self._data = self._model.createData()
        self._frame_names = tuple(str(f.name) for f in self._model.frames)
        return fid

    def frame_id(self, name: str) -> int:
        """Frame id of a link, joint or fixed frame by name; ModelError if unknown."""
        if not self._model.existFrame(name):
            links = [str(f.name) for f in self._model.frames if f.type == pin.FrameType.BODY]
            raise ModelError(
                f"{self._urdf_path}: no frame named {name!r}; "
                f"{_close_matches(name, self._frame_names)}links are {links}"
            )
        return int(self._model.getFrameId(name))

    # -- kinematics -----------------------------------------------------------

    def _vector(self, x: ArrayLike, name: str) -> FloatArray:
        v = np.asarray(x, dtype=np.float64)
        if v.shape != (self._n,):
            raise ModelError(
                f"{name} must have shape ({self._n},) for joints {list(self._joint_names)}, "
                f"got shape {v.shape}"
            )
        # One dot product is cheaper than isfinite().all() and catches inf and NaN.
        if not math.isfinite(v.dot(v)):
            raise ModelError(f"{name} must be finite and of sane magnitude, got {v.tolist()}")
        if self._from_pin is not None:
            v = v[self._from_pin]
        return v

    def _frame(self, frame_id: int) -> int:
        try:
            fid = operator.index(frame_id)
        except TypeError:
            raise ModelError(f"frame id must be an integer, got {frame_id!r}") from None
        if not 0 <= fid < self._model.nframes:
            raise ModelError(
                f"frame id {frame_id} out of range 0..{self._model.nframes - 1}; "
                f"get ids from RobotModel.frame_id(name)"
            )
        return fid

    def _jacobian_columns(self, J: FloatArray) -> FloatArray:
        return J if self._to_pin is None else J[..., self._to_pin]

    def _frames_checked(self, frame_ids: Sequence[int]) -> Sequence[int]:
        """``frame_ids`` as Python ints in range (ModelError otherwise); a tuple already
        checked is recognised by identity (the loop passes the same tuple every step)."""
        if frame_ids is self._checked_ids:
            return frame_ids
        nframes = self._model.nframes
        for fid in frame_ids:
            if type(fid) is not int or not 0 <= fid < nframes:
                return [self._frame(f) for f in frame_ids]  # converts numpy ints or raises
        if isinstance(frame_ids, tuple):
            self._checked_ids = frame_ids
        return frame_ids

    def point_kinematics(
        self, q: ArrayLike, qdot: ArrayLike, frame_ids: Sequence[int]
    ) -> PointKinematics:
        """Positions, velocities, Jacobians and Jdot qdot of k frames, one Pinocchio pass.

        Args:
            q: (n,) joint positions, rad (m).
            qdot: (n,) joint velocities, rad/s (m/s).
            frame_ids: k frame ids from ``frame_id``.

        Returns:
            PointKinematics with read-only arrays, world frame.

        Measured alternative, not kept: the Jacobians of all frames at once from the joint
        Jacobians (J_lin - p x J_ang on the supporting joints, bit-identical to
        ``getFrameJacobian``) is slower below ~30 frames, since positions and Jdot qdot
        still need a Pinocchio call per frame (2026-12-16, UR5 whole body, 21 frames).
        """
        model, data = self._model, self._data
        q_pin = self._vector(q, "q")
        v_pin = self._vector(qdot, "qdot")
        ids = self._frames_checked(frame_ids)
        k = len(ids)
        # One pass: placements, velocities and (qddot = 0) accelerations of all joints,
        # then the world Jacobians of all joints; per frame only cheap lookups remain.
        _forward(model, data, q_pin, v_pin, self._zero)
        _joint_jacobians(model, data)
        n = self._n
        position = np.empty((k, 3))
        drift = np.empty((k, 3))
        jacobian = np.empty((k, 3, n))
        world = _WORLD
        for i, fid in enumerate(ids):
            position[i] = _placement(model, data, fid).translation
            J6 = _frame_jacobian(model, data, fid, world)
            # Pinocchio hands a one-joint Jacobian back as a (6,) vector.
            jacobian[i] = J6[:3] if n > 1 else J6.reshape(6, 1)[:3]
            drift[i] = _classical_acceleration(model, data, fid, world).linear
        velocity = jacobian.dot(v_pin)
        out = object.__new__(PointKinematics)  # frozen: built without per-field __setattr__
        out.__dict__.update(
            position=_frozen(position),
            velocity=_frozen(velocity),
            jacobian=_frozen(self._jacobian_columns(jacobian)),
            drift=_frozen(drift),
        )
        return out

    def forward_position(self, q: ArrayLike, frame_id: int) -> FloatArray:
        """(3,) m, world position of a frame origin at joint positions q (n,)."""
        q_pin = self._vector(q, "q")
        fid = self._frame(frame_id)
        pin.forwardKinematics(self._model, self._data, q_pin)
        return _frozen(pin.updateFramePlacement(self._model, self._data, fid).translation.copy())

    def translational_jacobian(self, q: ArrayLike, frame_id: int) -> FloatArray:
        """(3, n) m/rad, world-aligned translational Jacobian of a frame origin at q."""
        q_pin = self._vector(q, "q")
        fid = self._frame(frame_id)
        J6 = pin.computeFrameJacobian(self._model, self._data, q_pin, fid, _WORLD)
        J = J6.reshape(6, self._n)[:3]  # (6,) when n == 1
        return _frozen(np.array(self._jacobian_columns(J)))

    # -- inertia --------------------------------------------------------------

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """(n, n) kg m^2 (kg for prismatic joints), joint-space inertia M(q), symmetric."""
        q_pin = self._vector(q, "q")
        upper = np.triu(pin.crba(self._model, self._data, q_pin))
        M = upper + np.triu(upper, 1).T
        if self._to_pin is not None:
            M = M[np.ix_(self._to_pin, self._to_pin)]
        return _frozen(np.array(M))

    def effective_mass(self, q: ArrayLike, frame_id: int, direction: ArrayLike) -> float:
        """Effective mass (kg) of a frame origin along a direction: (u^T J M^-1 J^T u)^-1.

        Args:
            q: (n,) joint positions.
            frame_id: frame whose origin is the contact point.
            direction: (3,) world direction; normalised here, so any non-zero length works.

        Raises:
            ModelError: zero direction, M(q) not positive definite, or a singular
                direction: u^T J M^-1 J^T u <= SINGULAR_DIRECTION_RATIO times the
                largest eigenvalue of J M^-1 J^T (the joints cannot move the point
                along u, so its effective mass is unbounded). Callers that need a
                number there should fall back to the ISO value M/2 + payload.
        """
        u = np.asarray(direction, dtype=np.float64)
        norm = float(np.linalg.norm(u)) if u.shape == (3,) else math.nan
        if not (math.isfinite(norm) and norm > 1e-12):
            raise ModelError(f"direction must be a finite non-zero 3-vector, got {u.tolist()}")
        u = u / norm
        J = self.translational_jacobian(q, frame_id)
        M = self.mass_matrix(q)
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            raise ModelError(
                f"{self._urdf_path}: mass matrix at q={np.asarray(q).tolist()} is not positive "
                f"definite (eigenvalues {np.linalg.eigvalsh(M).tolist()}); "
                f"give every moving link a positive mass and inertia"
            ) from None
        B = np.linalg.solve(L, J.T)  # (n, 3): J M^-1 J^T = B^T B
        inv_mass = B.T @ B  # (3, 3) 1/kg
        along = float(u @ inv_mass @ u)
        largest = float(np.linalg.eigvalsh(inv_mass)[-1])
        if not along > SINGULAR_DIRECTION_RATIO * largest or largest <= 0.0:
            raise ModelError(
                f"frame {self._frame_names[self._frame(frame_id)]!r} cannot move along "
                f"{u.tolist()} at q={np.asarray(q).tolist()} (u^T J M^-1 J^T u = {along:.3g} "
                f"1/kg vs largest {largest:.3g} 1/kg): the effective mass there is unbounded; "
                f"use the ISO value M/2 + payload instead"
            )
        return 1.0 / along
