"""Checks on a run's log: forward invariance, contact energy, path deviation, cycle time.

What "forward invariant" means here (math.md section 8, items 2 and 4), measured on the TRUE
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
from scipy.spatial import cKDTree

from isocert.filter import SafetyFilter
from isocert.loop import RunLog
from isocert.safeset import braking_bound

FloatArray = NDArray[np.float64]

SUSTAINED_CONTACT_S = 0.1


@dataclass(frozen=True)
class Contact:
    pair: int
    start_s: float
    duration_s: float
    speed_m_s: float  # largest approach speed during the contact
    energy_J: float


@dataclass(frozen=True)
class RegionOutcome:
    id: str
    worst_contact_energy_J: float
    e_max_J: float
    max_contact_speed_m_s: float
    v_pfl_m_s: float
    contacts: int  # point-model contacts (control-point spheres)
    geometric_contacts: int | None = None  # robot geometry vs region sphere (None: not checked)
    worst_geometric_energy_J: float | None = None

    @property
    def passed(self) -> bool:
        return self.worst_contact_energy_J <= self.e_max_J

    def to_json(self) -> dict[str, float | int | str | None]:
        return {
            "geometric_contacts": self.geometric_contacts,
            "worst_geometric_contact_energy_J": self.worst_geometric_energy_J,
            "id": self.id,
            "worst_contact_energy_J": self.worst_contact_energy_J,
            "e_max_J": self.e_max_J,
            "energy_ratio": self.worst_contact_energy_J / self.e_max_J
            if self.e_max_J > 0
            else (0.0 if self.worst_contact_energy_J == 0 else float("inf")),
            "max_contact_speed_m_s": self.max_contact_speed_m_s,
            "v_pfl_m_s": self.v_pfl_m_s,
            "contacts": self.contacts,
        }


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


def safe_set_violations(
    log: RunLog, safety: SafetyFilter
) -> tuple[NDArray[np.bool_], FloatArray, NDArray[np.bool_]]:
    """Per (step, pair): outside S (bool), the margin v_rel + B(d) [m/s], active (bool)."""
    T, P = log.d.shape
    outside = np.zeros((T, P), dtype=bool)
    margin = np.full((T, P), np.inf)
    active = np.zeros((T, P), dtype=bool)
    for p in range(P):
        for k in range(T):
            params = safety.safe_set(p, float(log.v_max[k, p]), float(log.a_max[k, p]))
            d, v = float(log.d[k, p]), float(log.v_rel[k, p])
            if d > params.d_max:
                continue
            active[k, p] = True
            bound = float(braking_bound(np.array([max(d, 0.0)]), params)[0])
            margin[k, p] = v + bound
            outside[k, p] = v < -bound
    return outside, margin, active


def contacts(log: RunLog, reduced_mass: FloatArray) -> list[Contact]:
    """Contact events per pair (runs of d <= 0); ``reduced_mass`` (P,) kg."""
    T, P = log.d.shape
    dt = float(log.t[1] - log.t[0]) if T > 1 else 0.0
    events: list[Contact] = []
    for p in range(P):
        touching = log.d[:, p] <= 0.0
        if not touching.any():
            continue
        edges = np.diff(np.concatenate([[0], touching.astype(np.int8), [0]]))
        for start, stop in zip(
            np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True
        ):
            # The approach speed at the step before the overlap counts too: it is the impact.
            lo = max(start - 1, 0)
            speed = float(np.max(np.maximum(-log.v_rel[lo:stop, p], 0.0)))
            energy = 0.5 * float(reduced_mass[p]) * speed * speed
            duration = float((stop - start) * dt)
            events.append(Contact(p, float(log.t[start]), duration, speed, energy))
    return events


def geometric_contacts(log: RunLog, region_id: str, reduced_mass: float) -> list[Contact] | None:
    """Contacts between the robot's collision geometry and a region's sphere, from the
    PyBullet distance series ``geom_d.<region id>`` (None when it was not logged).

    The approach speed along the contact normal is -d(distance)/dt (the derivative of the
    signed distance between closest points), by differences between steps; the energy is
    E = 1/2 mu v^2 with the region's reduced mass (ISO m_r for every link)."""
    series = log.extra.get(f"geom_d.{region_id}")
    if series is None:
        return None
    T = len(series)
    if T < 2:
        return []
    dt = float(log.t[1] - log.t[0])
    approach = np.concatenate([[0.0], -np.diff(series) / dt])
    touching = series <= 0.0
    events: list[Contact] = []
    edges = np.diff(np.concatenate([[0], touching.astype(np.int8), [0]]))
    for start, stop in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        speed = float(np.max(np.maximum(approach[start:stop], 0.0)))
        energy = 0.5 * reduced_mass * speed * speed
        events.append(Contact(-1, float(log.t[start]), float((stop - start) * dt), speed, energy))
    return events


def path_deviation(executed: FloatArray, nominal_path: FloatArray) -> tuple[float, float]:
    """(max, rms) distance [m] from each executed point (T, 3) to the nominal path (M, 3)."""
    if len(executed) == 0:
        return 0.0, 0.0
    dist, _ = cKDTree(nominal_path).query(executed)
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
