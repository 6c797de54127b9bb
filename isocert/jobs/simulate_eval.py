"""The facts of a run that ``isocert simulate`` reads from its log after the loop: the worst
contact's sentence facts (``outcome_of``), each control-point contact's robot and person shares
(``attribute_point``), and the pairs' regions and reduced masses."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from isocert.evidence.checks import CONTROL_POINT, Contact, with_shares
from isocert.evidence.verdict import energy_ratio
from isocert.human import HumanSamples
from isocert.methods import Outcome
from isocert.model.build import Cell
from isocert.sim.loop import HumanTrack, RunLog

if TYPE_CHECKING:
    from isocert.jobs.simulate import RunResult

#: Joint speeds below this count as "the robot was at rest" in a run's sentence [rad/s].
REST_RAD_S = 1e-3


def outcome_of(cell: Cell, r: RunResult, frame_ids: tuple[int, ...], track: HumanTrack) -> Outcome:
    """The facts of a run's sentence: the worst contact of the worst region (point model or
    robot link), with the robot's and the person's speed toward each other at it."""
    ratios = [energy_ratio(g.worst_contact_energy_J, g.e_max_J) for g in r.regions]
    strictest = min(cell.regions, key=lambda g: g.limits.v_pfl_m_s)
    touched = [i for i, g in enumerate(r.regions) if g.contacts > 0]
    if not touched:
        return Outcome(
            r.cycle_time_s, 0.0, None, 0.0, None, None, strictest.limits.v_pfl_m_s, r.log
        )
    worst = max(touched, key=lambda i: (ratios[i], r.regions[i].worst_contact_energy_J))
    region = r.regions[worst]
    mine = [c for c in r.contacts if c.region == region.id]
    c = max(mine, key=lambda c: (c.energy_J, c.speed_m_s))
    geometric_only = not any(x.kind == CONTROL_POINT for x in mine)
    k = int(np.searchsorted(r.log.t, c.start_s))
    near = r.log.qdot[max(k - 1, 0) : k + 1]
    at_rest = bool(near.size) and float(np.abs(near).max()) < REST_RAD_S
    longest = max((x.duration_s for x in r.contacts), default=0.0)
    sustained = sum(x.sustained for x in r.contacts)
    return Outcome(
        r.cycle_time_s,
        ratios[worst],
        region.id,
        region.max_contact_speed_m_s,
        c.robot_speed_m_s,
        c.person_speed_m_s,
        region.v_pfl_m_s,
        r.log,
        longest,
        int(sustained),
        geometric_only,
        at_rest,
    )


def pair_masses(cell: Cell) -> np.ndarray:
    """(P,) kg: the reduced mass of each pair's body region."""
    return np.array([cell.regions[r].limits.reduced_mass_kg for r in region_of_pair(cell)])


def region_of_pair(cell: Cell) -> list[int]:
    R = len(cell.regions)
    return [r for _ in cell.control_points for r in range(R)]


def attribute_point(cell: Cell, c: Contact, log: RunLog, human: HumanSamples, mu: float) -> Contact:
    """The robot's and the person's components along the line of centres at the impact:
    robot -u . v_e, person u . v_h, with u from the person's centre to the control point."""
    if len(log.t) == 0:
        return c
    k = min(int(np.searchsorted(log.t, c.impact_s)), len(log.t) - 1)
    R = len(cell.regions)
    point, region = cell.control_points[c.pair // R], cell.regions[c.pair % R]
    kin = cell.robot.point_kinematics(log.q[k], log.qdot[k], [point.frame_id])
    h = human.names.index(region.id)
    dx = kin.position[0] - human.position[k, h]
    rho = float(np.linalg.norm(dx))
    if rho < 1e-9:
        return c
    u = dx / rho
    robot = -float(np.dot(u, kin.velocity[0]))
    person = float(np.dot(u, human.velocity[k, h]))
    return with_shares(c, robot, person, mu)
