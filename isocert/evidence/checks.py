"""Checks on a run's log: forward invariance, contact energy, path deviation, cycle time.

What "forward invariant" means here (docs/method.md section 8, items 2 and 4), measured on the TRUE
human motion, never inferred from the controller's barrier:

- a step is outside the safe set when an active pair's true state (d, v_rel) violates S
  built from the true bounds v_max, a_max at that step: for d > 0, S itself; for d <= 0 (a
  contact, where the point model overlaps) the edge condition v_rel >= -v_PFL;
- a contact is a run of steps with d <= 0; its energy is E = 1/2 mu v^2 with v the largest
  approach speed max(-v_rel, 0) during it, compared with E_max of the region; contacts longer
  than ``SUSTAINED_CONTACT_S`` are flagged as sustained (quasi-static: a kinematic simulation
  cannot judge their force);
- the controller's own counts (outside the covering, infeasible QPs, fallbacks) are reported
  beside, as the filter saw them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.evidence.nearest import nearest_distances
from isocert.evidence.safeset_runs import safe_set_violations as safe_set_violations
from isocert.evidence.safeset_runs import (
    safe_set_violations_by_step as safe_set_violations_by_step,
)
from isocert.evidence.sensing_checks import SensingBound as SensingBound
from isocert.evidence.sensing_checks import sensing_bound_check as sensing_bound_check
from isocert.human import HumanSamples
from isocert.sim.loop import GEOM_SERIES_PREFIX, LINK_NORMAL_PREFIX, LINK_SERIES_PREFIX, RunLog
from isocert.sim.timing import WAYPOINT_TOLERANCE_FRACTION as WAYPOINT_TOLERANCE_FRACTION
from isocert.sim.timing import WAYPOINT_TOLERANCE_MAX_M as WAYPOINT_TOLERANCE_MAX_M
from isocert.sim.timing import waypoint_tolerance as waypoint_tolerance

FloatArray = NDArray[np.float64]

SUSTAINED_CONTACT_S = 0.1


#: Kinds of contact: a control-point sphere of the point model, or a robot link's geometry.
CONTROL_POINT, LINK = "control_point", "link"


@dataclass(frozen=True)
class Contact:
    """One contact event: a run of steps with distance <= 0 between one robot part and one
    body region.

    Attributes:
        pair: index of the control-point pair; -1 for a link contact.
        start_s: first step in contact, s.
        duration_s: steps in contact x dt, s.
        speed_m_s: largest approach speed along the contact normal, m/s, from the step
            before the contact (the impact) to its end.
        energy_J: 1/2 mu speed^2, J.
        region: body region id.
        robot_part: the control point (kind ``control_point``) or robot link (``link``).
        kind: ``control_point`` or ``link``.
        at_start: the contact was already there at t = 0 (its impact speed is unknown).
        impact_s: time of the largest approach speed (the impact), s.
        robot_speed_m_s: the robot's velocity component toward the person along the
            contact normal at the impact, m/s (None: not attributed).
        person_speed_m_s: the person's component toward the robot, m/s; the two add up to
            ``speed_m_s``.
        robot_energy_J: 1/2 mu max(robot_speed, 0)^2, J: the robot's share.
        driver: ``robot-driven``, ``shared`` or ``person-driven`` (``attribute``).
    """

    pair: int
    start_s: float
    duration_s: float
    speed_m_s: float
    energy_J: float
    region: str = ""
    robot_part: str = ""
    kind: str = CONTROL_POINT
    at_start: bool = False
    impact_s: float = 0.0
    robot_speed_m_s: float | None = None
    person_speed_m_s: float | None = None
    robot_energy_J: float | None = None
    driver: str | None = None

    @property
    def sustained(self) -> bool:
        return self.duration_s > SUSTAINED_CONTACT_S

    def to_json(self, pair_names: tuple[str, ...] = ()) -> dict[str, object]:
        return {
            "region": self.region,
            "robot_part": self.robot_part,
            "kind": self.kind,
            "pair": pair_names[self.pair] if 0 <= self.pair < len(pair_names) else None,
            "start_s": self.start_s,
            "duration_s": self.duration_s,
            "speed_m_s": self.speed_m_s,
            "energy_J": self.energy_J,
            "sustained": self.sustained,
            "at_start": self.at_start,
            "impact_s": self.impact_s,
            "robot_speed_m_s": self.robot_speed_m_s,
            "person_speed_m_s": self.person_speed_m_s,
            "robot_energy_J": self.robot_energy_J,
            "driver": self.driver,
        }


def energy_ratio_or_none(energy_J: float, e_max_J: float) -> float | None:
    """E / E_max; None where E_max = 0 and E > 0 (no contact is permitted: no finite ratio),
    0 where E = 0."""
    if energy_J <= 0.0:
        return 0.0
    return energy_J / e_max_J if e_max_J > 0.0 else None


@dataclass(frozen=True)
class RegionOutcome:
    """Every contact with one body region in one run (point model and robot geometry).

    ``contacts`` counts both kinds; ``geometric_contacts`` is None when no geometry was
    checked (the kinematic loop without PyBullet)."""

    id: str
    worst_contact_energy_J: float
    e_max_J: float
    max_contact_speed_m_s: float
    v_pfl_m_s: float
    contacts: int
    control_point_contacts: int = 0
    geometric_contacts: int | None = None
    worst_geometric_energy_J: float | None = None
    worst_contact_part: str | None = None  # robot part of the worst contact

    @property
    def passed(self) -> bool:
        return self.worst_contact_energy_J <= self.e_max_J

    def to_json(self) -> dict[str, float | int | str | bool | None]:
        return {
            "id": self.id,
            "worst_contact_energy_J": self.worst_contact_energy_J,
            "e_max_J": self.e_max_J,
            "energy_ratio": energy_ratio_or_none(self.worst_contact_energy_J, self.e_max_J),
            "contact_not_permitted": self.e_max_J <= 0.0,
            "max_contact_speed_m_s": self.max_contact_speed_m_s,
            "v_pfl_m_s": self.v_pfl_m_s,
            "contacts": self.contacts,
            "control_point_contacts": self.control_point_contacts,
            "geometric_contacts": self.geometric_contacts,
            "worst_geometric_contact_energy_J": self.worst_geometric_energy_J,
            "worst_contact_part": self.worst_contact_part,
        }


def region_outcome(
    region_id: str,
    e_max_J: float,
    v_pfl_m_s: float,
    point: list[Contact],
    geometric: list[Contact] | None,
) -> RegionOutcome:
    """The outcome of one region from its control-point and geometric contacts."""
    every = point + (geometric or [])
    worst = max(every, key=lambda c: c.energy_J, default=None)
    return RegionOutcome(
        id=region_id,
        worst_contact_energy_J=worst.energy_J if worst else 0.0,
        e_max_J=e_max_J,
        max_contact_speed_m_s=max((c.speed_m_s for c in every), default=0.0),
        v_pfl_m_s=v_pfl_m_s,
        contacts=len(every),
        control_point_contacts=len(point),
        geometric_contacts=None if geometric is None else len(geometric),
        worst_geometric_energy_J=None
        if geometric is None
        else max((c.energy_J for c in geometric), default=0.0),
        worst_contact_part=worst.robot_part if worst else None,
    )


@dataclass(frozen=True)
class Invariance:
    h_min: float | None  # smallest controller barrier over active steps (None: never active)
    steps_outside_covering: int
    steps_outside_safe_set: int
    first_outside_safe_set_s: float | None
    worst_safe_set_margin_m_s: float | None  # most negative v_rel + B(d) over active steps
    infeasible_steps: int
    fallback_steps: int
    fallback_reasons: dict[str, int]
    active_steps: int
    a_max_clipped_steps: int

    def to_json(self) -> dict[str, object]:
        return dict(vars(self))


def _events(
    distance: FloatArray, approach: FloatArray, t: FloatArray, dt: float
) -> list[tuple[int, int, float, int]]:
    """(start, stop, speed, impact) of each run of ``distance <= 0``; speed is the largest
    of ``approach`` (m/s, >= 0 counted) from the step before the run to its last step, at
    step ``impact``."""
    touching = distance <= 0.0
    if not touching.any():
        return []
    edges = np.diff(np.concatenate([[0], touching.astype(np.int8), [0]]))
    out = []
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        lo = max(int(start) - 1, 0)
        raw = np.asarray(approach[lo:stop], dtype=np.float64)
        if not np.all(np.isfinite(raw)):
            # fail closed: a contact whose speed cannot be known is never 0 J
            raise ModelError(
                f"a non-finite approach speed during the contact at step {int(start)}: the "
                "run's log is corrupt, so its contact energy cannot be checked"
            )
        window = np.maximum(raw, 0.0)
        k = int(np.argmax(window))
        out.append((int(start), int(stop), float(window[k]), lo + k))
    return out


def _dt(log: RunLog) -> float:
    return float(log.t[1] - log.t[0]) if len(log.t) > 1 else 0.0


def contacts(
    log: RunLog,
    reduced_mass: FloatArray,
    pair_regions: tuple[str, ...] = (),
    pair_points: tuple[str, ...] = (),
) -> list[Contact]:
    """Contact events of the point model per pair (runs of d <= 0 between a control-point
    sphere and a region sphere); ``reduced_mass`` (P,) kg; ``pair_regions`` and
    ``pair_points`` (P,) name each pair's region and control point."""
    P = log.d.shape[1]
    dt = _dt(log)
    events: list[Contact] = []
    for p in range(P):
        for start, stop, speed, impact in _events(log.d[:, p], -log.v_rel[:, p], log.t, dt):
            events.append(
                Contact(
                    impact_s=float(log.t[impact]),
                    pair=p,
                    start_s=float(log.t[start]),
                    duration_s=float((stop - start) * dt),
                    speed_m_s=speed,
                    energy_J=0.5 * float(reduced_mass[p]) * speed * speed,
                    region=pair_regions[p] if p < len(pair_regions) else "",
                    robot_part=pair_points[p] if p < len(pair_points) else "",
                    kind=CONTROL_POINT,
                    at_start=start == 0,
                )
            )
    return events


def geometric_contacts(
    log: RunLog,
    region_id: str,
    reduced_mass: float,
    human_velocity: FloatArray | None = None,
) -> list[Contact] | None:
    """Contacts between each robot link's collision geometry and a region's sphere, from the
    PyBullet series ``geom_link_d.<region id>@<link>`` (``geom_d.<region id>``, the minimum
    over links, when no per-link series was logged); None when no geometry was logged.

    The approach speed along the contact normal is -d(distance)/dt (the rate of the signed
    distance between closest points), by differences between steps; the energy is
    E = 1/2 mu v^2 with the region's reduced mass (ISO m_r for every link). With the
    region's true velocity ``human_velocity`` (T, 3) m/s and the logged contact normals,
    each contact is attributed (``attribute``)."""
    prefix = f"{LINK_SERIES_PREFIX}{region_id}@"
    series = {k[len(prefix) :]: v for k, v in log.extra.items() if k.startswith(prefix)}
    overall = log.extra.get(f"{GEOM_SERIES_PREFIX}{region_id}")
    if overall is None and not series:
        return None
    if not series and overall is not None:
        series = {"robot geometry": overall}
    dt = _dt(log)
    events: list[Contact] = []
    for link, d in series.items():
        if len(d) < 1:
            continue
        rate = (
            np.concatenate([[0.0], -np.diff(d) / dt]) if dt > 0 and len(d) > 1 else np.zeros(len(d))
        )
        for start, stop, speed, impact in _events(np.asarray(d), rate, log.t, dt):
            events.append(
                Contact(
                    impact_s=float(log.t[impact]),
                    pair=-1,
                    start_s=float(log.t[start]),
                    duration_s=float((stop - start) * dt),
                    speed_m_s=speed,
                    energy_J=0.5 * reduced_mass * speed * speed,
                    region=region_id,
                    robot_part=link,
                    kind=LINK,
                    at_start=start == 0,
                )
            )
    if human_velocity is not None:
        events = [_attribute_link(c, log, region_id, reduced_mass, human_velocity) for c in events]
    events.sort(key=lambda c: (c.start_s, c.robot_part))
    return events


#: A contact is robot-driven when the person contributes at most this fraction of the
#: approach speed along the contact normal, person-driven when the robot contributes at
#: most this fraction, shared otherwise.
ATTRIBUTION_FRACTION = 0.25


def attribute(approach_m_s: float, robot_m_s: float, person_m_s: float) -> str:
    """``robot-driven`` / ``shared`` / ``person-driven`` from the two components toward each
    other along the contact normal (m/s; a negative one moves away)."""
    if approach_m_s <= 0.0:
        return "no approach"  # a contact without closing speed (resting, or at t = 0)
    if person_m_s <= ATTRIBUTION_FRACTION * approach_m_s:
        return "robot-driven"
    if robot_m_s <= ATTRIBUTION_FRACTION * approach_m_s:
        return "person-driven"
    return "shared"


def with_shares(contact: Contact, robot_m_s: float, person_m_s: float, mu: float) -> Contact:
    """``contact`` with the robot's and the person's components (m/s) and the driver."""
    from dataclasses import replace

    r = float(np.nan_to_num(robot_m_s))
    h = float(np.nan_to_num(person_m_s))
    return replace(
        contact,
        robot_speed_m_s=r,
        person_speed_m_s=h,
        robot_energy_J=0.5 * mu * max(r, 0.0) ** 2,
        driver=attribute(contact.speed_m_s, r, h),
    )


def _attribute_link(
    c: Contact, log: RunLog, region_id: str, mu: float, human_velocity: FloatArray
) -> Contact:
    """The person's component is n . v_h with n the logged normal (sphere toward link);
    the robot's is the rest of the measured approach speed."""
    key = f"{LINK_NORMAL_PREFIX}{region_id}@{c.robot_part}"
    axes = [log.extra.get(f"{key}.{a}") for a in "xyz"]
    if any(a is None for a in axes):
        return c
    k = int(np.searchsorted(log.t, c.impact_s))
    k = min(max(k, 0), len(log.t) - 1)
    n = np.array([float(a[k]) for a in axes if a is not None])
    norm = float(np.linalg.norm(n))
    if norm < 1e-9 or k >= len(human_velocity):
        return c
    person = float(np.dot(n / norm, human_velocity[k]))
    return with_shares(c, c.speed_m_s - person, person, mu)


def path_deviation(executed: FloatArray, nominal_path: FloatArray) -> tuple[float, float]:
    """(max, rms) distance [m] from each executed point (T, 3) to the nominal path (M, 3)."""
    if len(executed) == 0:
        return 0.0, 0.0
    dist = nearest_distances(executed, nominal_path)
    return float(np.max(dist)), float(np.sqrt(np.mean(dist * dist)))


def invariance(
    log: RunLog, outside: NDArray[np.bool_], margin: FloatArray, active: NDArray[np.bool_]
) -> Invariance:
    step_outside = outside.any(axis=1)
    any_active = log.active.any(axis=1) if log.active.size else np.zeros(len(log.t), bool)
    h_active = log.h[log.active] if log.active.size else np.zeros(0)
    k_first = int(np.argmax(step_outside)) if step_outside.any() else None
    finite = margin[active]
    return Invariance(
        h_min=float(h_active.min()) if h_active.size else None,
        steps_outside_covering=int(log.outside_covering.sum()),
        steps_outside_safe_set=int(step_outside.sum()),
        first_outside_safe_set_s=float(log.t[k_first]) if k_first is not None else None,
        worst_safe_set_margin_m_s=float(finite.min()) if finite.size else None,
        infeasible_steps=int(log.infeasible.sum()),
        fallback_steps=int(log.fallback.sum()),
        fallback_reasons={
            str(r): int(np.sum(log.fallback_reason == r))
            for r in sorted(set(log.fallback_reason.tolist()) - {""})
        },
        active_steps=int(any_active.sum()),
        a_max_clipped_steps=int(log.a_max_clipped.sum()),
    )


@dataclass(frozen=True)
class TaskProgress:
    """How far a run got along its task: targets (every segment end of every cycle) reached
    in order by the executed task point, within ``tolerance_m``.

    Attributes:
        reached: targets reached in order.
        targets: targets of the whole task.
        path_length_m: length of the executed task-point path, m.
        tolerance_m: the distance within which a target counts as reached, m.
        worst_miss_m: the largest closest approach to a target reached, m (0 if none).
    """

    reached: int
    targets: int
    path_length_m: float
    tolerance_m: float
    worst_miss_m: float

    @property
    def complete(self) -> bool:
        return self.targets > 0 and self.reached == self.targets

    def to_json(self) -> dict[str, object]:
        return {
            "targets_reached": self.reached,
            "targets": self.targets,
            "complete": self.complete,
            "path_length_m": self.path_length_m,
            "waypoint_tolerance_m": self.tolerance_m,
            "worst_waypoint_miss_m": self.worst_miss_m,
        }


def task_progress(executed: FloatArray, targets: FloatArray) -> TaskProgress:
    """Targets (K, 3) m reached in order by the executed points (T, 3) m, each within
    ``waypoint_tolerance(targets)``.

    A run that never moves, or stops short, cannot be credited with the cycle time of the
    nominal task: a closed task ends where it starts, so "at the final waypoint" alone
    would hold for a robot that never left it."""
    executed = np.asarray(executed, dtype=np.float64).reshape(-1, 3)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    tol = waypoint_tolerance(targets)
    length = _path_length(executed)
    k, worst = 0, 0.0
    for i in range(len(targets)):
        dist = np.linalg.norm(executed[k:] - targets[i], axis=1)
        hit = np.flatnonzero(dist <= tol)
        if hit.size == 0:
            return TaskProgress(i, len(targets), length, tol, worst)
        j = int(hit[0])
        # the closest approach while near this target, before heading on
        away = np.flatnonzero(dist[j:] > tol)
        end = j + (int(away[0]) if away.size else len(dist) - j)
        worst = max(worst, float(dist[j:end].min()))
        k += j
    return TaskProgress(len(targets), len(targets), length, tol, worst)


def _path_length(x: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum()) if len(x) > 1 else 0.0


@dataclass(frozen=True)
class GapOverlap:
    """An interval where a region's recorded position is a placeholder (a tracking gap
    longer than the take's ``max_gap_s``) while the run's filter was active."""

    region: str
    start_s: float
    end_s: float
    active_overlap_s: float

    def to_json(self) -> dict[str, object]:
        return dict(vars(self))


def gaps_in_window(
    human: HumanSamples, t: FloatArray, active: NDArray[np.bool_]
) -> tuple[GapOverlap, ...]:
    """Untrusted human positions (``human.valid`` False) at steps where any pair was
    active; ``t`` (T,) s and ``active`` (T, P) of the run."""
    T = len(t)
    if T == 0 or human.valid.shape[0] == 0:
        return ()
    any_active: NDArray[np.bool_] = (
        np.asarray(active.any(axis=1)) if active.size else np.zeros(T, dtype=bool)
    )
    dt = human.dt
    out = []
    for i, rid in enumerate(human.names):
        bad = ~human.valid[:T, i]
        if not bad.any():
            continue
        edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            overlap = int(any_active[a:b].sum())
            if overlap:
                out.append(GapOverlap(rid, float(t[a]), float(t[b - 1]), overlap * dt))
    return tuple(out)


#: Human speed beyond which a motion is taken as implausible [m/s] when it lasts longer
#: than ``IMPLAUSIBLE_SPEED_DURATION_S``: far above the 2.0 m/s hand/arm approach speed of
#: ISO 13855 and above the ~2-4 m/s of fast arm movements reported for people at work; such
#: numbers point at a wrong unit, rate or placement, or at marker jumps.
IMPLAUSIBLE_HUMAN_SPEED_M_S = 5.0
IMPLAUSIBLE_SPEED_DURATION_S = 0.1


@dataclass(frozen=True)
class HumanSpeed:
    """Peak speed of one region's true motion and how long it stayed above the limit."""

    region: str
    peak_speed_m_s: float
    longest_above_limit_s: float

    @property
    def implausible(self) -> bool:
        return self.longest_above_limit_s > IMPLAUSIBLE_SPEED_DURATION_S

    def to_json(self) -> dict[str, object]:
        return {
            "region": self.region,
            "peak_speed_m_s": self.peak_speed_m_s,
            "longest_above_limit_s": self.longest_above_limit_s,
            "limit_m_s": IMPLAUSIBLE_HUMAN_SPEED_M_S,
            "implausible": self.implausible,
        }


def human_speeds(human: HumanSamples) -> tuple[HumanSpeed, ...]:
    """Per region: the peak of |v| (m/s) of the true motion and the longest run above
    ``IMPLAUSIBLE_HUMAN_SPEED_M_S`` (s); a non-finite speed counts as above the limit."""
    out = []
    dt = human.dt
    for i, rid in enumerate(human.names):
        speed = np.linalg.norm(human.velocity[:, i], axis=1)
        above = ~(speed <= IMPLAUSIBLE_HUMAN_SPEED_M_S)  # NaN counts as above
        longest = 0
        if above.any():
            edges = np.diff(np.concatenate([[0], above.astype(np.int8), [0]]))
            longest = int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))
        finite = speed[np.isfinite(speed)]
        peak = float(finite.max()) if finite.size else 0.0
        out.append(HumanSpeed(rid, peak, longest * dt))
    return tuple(out)
