"""The dynamic plant of a PyBullet world (``sim.mode: dynamic``) and the plant of a mode.

``DynamicPlant`` executes the filter's joint accelerations through PyBullet's velocity
motors (``PyBulletWorld.drive``); ``make_plant`` picks it or ``loop.KinematicPlant``. Both
are re-exported by ``isocert.sim.world``. Units: SI (rad, rad/s, N m).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

import numpy as np

from isocert.errors import ModelError
from isocert.sim.loop import FloatArray, KinematicPlant, Plant

if TYPE_CHECKING:
    from isocert.sim.world import PyBulletWorld

__all__ = ["SATURATION_FRACTION", "DynamicPlant", "Mode", "make_plant"]

Mode = Literal["kinematic", "dynamic"]
#: A motor whose torque reaches this fraction of its limit counts as saturated.
SATURATION_FRACTION = 0.999
_MODES: tuple[Mode, ...] = ("kinematic", "dynamic")


class DynamicPlant:
    """``loop.Plant`` through PyBullet's velocity motors: target qdot + qddot dt, one step.

    The world is reset to the (q, qdot) it is given whenever they differ from its own state
    (the first step, or a caller that integrates elsewhere). Per call it records whether a
    motor hit its force limit and the tracking error max |qdot_next - target| (rad/s).

    Raises (from ``step``): ModelError if the simulation returns a non-finite state.
    """

    def __init__(self, world: PyBulletWorld) -> None:
        self.world = world
        self.saturated: list[bool] = []
        self.tracking_error: list[float] = []

    def step(
        self, q: FloatArray, qdot: FloatArray, qddot: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        world = self.world
        now = world.state()
        if not (np.array_equal(now.q, q) and np.array_equal(now.qdot, qdot)):
            world.set_configuration(q, qdot)
        target = np.asarray(qdot, dtype=np.float64) + np.asarray(qddot, dtype=np.float64) * world.dt
        after = world.drive(target)
        if not (np.all(np.isfinite(after.q)) and np.all(np.isfinite(after.qdot))):
            raise ModelError(
                f"the PyBullet step from q = {np.round(q, 6).tolist()} rad with target "
                f"velocity {np.round(target, 6).tolist()} rad/s gave a non-finite state; "
                f"check the URDF inertias and the time step dt = {world.dt} s"
            )
        limit = SATURATION_FRACTION * world.motor_force
        self.saturated.append(bool(np.any(np.abs(after.torque) >= limit)))
        self.tracking_error.append(float(np.max(np.abs(after.qdot - target))))
        return np.array(after.q), np.array(after.qdot)


def make_plant(world: PyBulletWorld, mode: str) -> Plant:
    """The plant of ``sim.mode``: ``kinematic`` (ideal integration) or ``dynamic``."""
    if mode == "kinematic":
        return KinematicPlant(world.dt)
    if mode == "dynamic":
        return DynamicPlant(world)
    raise ModelError(f"sim.mode must be one of {list(_MODES)}, got {mode!r}")
