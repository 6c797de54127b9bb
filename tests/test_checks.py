"""The checks on a run's log, each on a hand-made log that must be flagged beside one that
must not: contacts (point model and robot links), sustained contacts, steps outside S, task
progress, tracking gaps in the active window and implausible human speed.

Every expectation is computed here by hand (exact binary fractions where possible), never
by calling the function under test a second time.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from isocert.errors import ModelError
from isocert.evidence.checks import (
    IMPLAUSIBLE_HUMAN_SPEED_M_S,
    LINK,
    SUSTAINED_CONTACT_S,
    Contact,
    GapOverlap,
    contacts,
    energy_ratio_or_none,
    gaps_in_window,
    geometric_contacts,
    human_speeds,
    invariance,
    path_deviation,
    region_outcome,
    safe_set_violations,
    task_progress,
    waypoint_tolerance,
)
from isocert.human.motion import GapReport, HumanSamples
from isocert.sim.loop import RunLog, _empty_log

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "cells" / "ur5_paper.yaml"


def _log(T: int, P: int = 1, dt: float = 0.125, n: int = 1) -> RunLog:
    log = _empty_log(T, n, P)
    log.t = np.arange(T) * dt
    log.d = np.ones((T, P))  # far apart unless a test says otherwise
    log.steps = T
    return log


# ---------------------------------------------------------------------------------------------
# Point-model contacts


def test_contacts_flags_exactly_the_touching_steps_with_the_impact_speed_of_the_step_before() -> (
    None
):
    log = _log(10, P=2)
    # pair 0: contact at steps 4 and 5; the approach was fastest at step 3, just before it
    log.d[:, 0] = [1.0, 0.5, 0.25, 0.125, 0.0, -0.0625, 0.125, 0.5, 1.0, 1.0]
    log.v_rel[:, 0] = [0.0, -0.25, -0.5, -1.5, -0.5, -0.25, 2.0, 0.0, 0.0, 0.0]
    # pair 1 touches from t = 0 (speed unknown before the log) until step 1, then again at 9
    log.d[:, 1] = [-0.125, 0.0, 0.25, 1, 1, 1, 1, 1, 0.5, 0.0]
    log.v_rel[:, 1] = [-0.5, 0.0, 0.5, 0, 0, 0, 0, 0, -0.25, -0.75]
    mu = np.array([2.0, 0.5])
    events = contacts(log, mu, ("arm", "hand"), ("tool0", "wrist_3_link"))
    assert [(c.pair, c.start_s, c.duration_s) for c in events] == [
        (0, 0.5, 0.25),
        (1, 0.0, 0.25),
        (1, 1.125, 0.125),
    ]
    first = events[0]
    assert first.speed_m_s == 1.5  # from step 3, the step before the contact
    assert first.energy_J == 0.5 * 2.0 * 1.5**2 == 2.25
    assert (first.region, first.robot_part, first.kind, first.at_start) == (
        "arm",
        "tool0",
        "control_point",
        False,
    )
    assert events[1].at_start and events[1].speed_m_s == 0.5
    assert events[1].energy_J == 0.5 * 0.5 * 0.25
    # the last contact: step 8 (0.25) before it, step 9 (0.75) in it
    assert events[2].speed_m_s == 0.75 and not events[2].at_start


def test_contacts_separating_motion_counts_as_zero_speed_and_no_contact_gives_none() -> None:
    log = _log(4)
    log.d[:, 0] = [0.5, 0.0, 0.5, 1.0]
    log.v_rel[:, 0] = [0.5, 0.25, 1.0, 1.0]  # moving apart throughout
    (event,) = contacts(log, np.array([2.0]))
    assert (event.speed_m_s, event.energy_J) == (0.0, 0.0)
    log.d[:, 0] = [0.5, 1e-12, 0.5, 1.0]
    assert contacts(log, np.array([2.0])) == []


# ---------------------------------------------------------------------------------------------
# Link (geometric) contacts


def test_geometric_contact_names_link_and_region_with_speed_along_the_normal() -> None:
    log = _log(8)
    fore = np.array([0.5, 0.25, 0.0625, -0.0625, -0.125, -0.125, 0.25, 0.5])
    wrist = np.full(8, 0.375)
    log.extra = {
        "geom_link_d.hand@forearm_link": fore,
        "geom_link_d.hand@wrist_1_link": wrist,
        "geom_d.hand": np.minimum(fore, wrist),
        "geom_link_d.arm@forearm_link": np.full(8, 0.5),
    }
    events = geometric_contacts(log, "hand", reduced_mass=2.0)
    assert events is not None and len(events) == 1
    (c,) = events
    assert (c.region, c.robot_part, c.kind, c.pair) == ("hand", "forearm_link", LINK, -1)
    assert (c.start_s, c.duration_s) == (3 * 0.125, 3 * 0.125)
    # -d(distance)/dt by steps: 2.0, 1.5, 1.0, 0.5, 0.0, -3.0, -2.0 m/s from step 1 on; the
    # largest from the step before the contact (step 2: 1.5) to its end (step 5).
    assert c.speed_m_s == 1.5
    assert c.energy_J == 0.5 * 2.0 * 1.5 * 1.5 == 2.25
    assert c.sustained and not c.at_start  # 0.375 s > 0.1 s
    assert geometric_contacts(log, "arm", 2.0) == []


def test_geometric_contacts_of_several_links_sorted_and_named() -> None:
    log = _log(6, dt=0.25)
    log.extra = {
        "geom_link_d.hand@wrist_2_link": np.array([0.5, 0.25, 0.0, 0.0, 0.25, 0.5]),
        "geom_link_d.hand@forearm_link": np.array([-0.25, -0.25, 0.25, 0.5, 0.0, 0.5]),
    }
    events = geometric_contacts(log, "hand", 1.0)
    assert events is not None
    got = [(c.robot_part, c.start_s, c.duration_s, c.speed_m_s, c.at_start) for c in events]
    assert got == [
        ("forearm_link", 0.0, 0.5, 0.0, True),
        ("wrist_2_link", 0.5, 0.5, 1.0, False),  # 0.25 m in 0.25 s before and at contact
        ("forearm_link", 1.0, 0.25, 2.0, False),  # 0.5 m in 0.25 s
    ]


def test_geometric_contacts_without_link_series_use_the_minimum_and_none_without_geometry() -> None:
    log = _log(4, dt=0.5)
    assert geometric_contacts(log, "hand", 1.0) is None
    log.extra = {"geom_d.hand": np.array([0.5, -0.5, 0.5, 0.5])}
    (c,) = geometric_contacts(log, "hand", 4.0) or []
    assert (c.robot_part, c.speed_m_s, c.energy_J) == ("robot geometry", 2.0, 8.0)


@pytest.mark.parametrize(("steps", "sustained"), [(50, False), (51, True)])
def test_a_contact_longer_than_a_tenth_of_a_second_is_sustained(
    steps: int, sustained: bool
) -> None:
    dt = 0.002
    T = 100
    log = _log(T, dt=dt)
    d = np.full(T, 0.5)
    d[10 : 10 + steps] = -0.001
    log.extra = {"geom_link_d.hand@forearm_link": d}
    (link,) = geometric_contacts(log, "hand", 1.0) or []
    log.d[:, 0] = d
    (point,) = contacts(log, np.array([1.0]))
    for c in (link, point):
        assert c.duration_s == steps * dt
        assert c.sustained is sustained
    assert SUSTAINED_CONTACT_S == 0.1 and 50 * dt == 0.1


def test_region_outcome_counts_link_contacts_and_names_the_worst_part() -> None:
    point = [Contact(0, 1.0, 0.002, 0.125, 0.5 * 2 * 0.125**2, "hand", "tool0")]
    link = [Contact(-1, 2.0, 0.004, 0.5, 0.25, "hand", "forearm_link", LINK)]
    out = region_outcome("hand", 0.1, 0.3, point, link)
    assert (out.contacts, out.control_point_contacts, out.geometric_contacts) == (2, 1, 1)
    assert (out.worst_contact_energy_J, out.worst_contact_part) == (0.25, "forearm_link")
    assert out.worst_geometric_energy_J == 0.25 and out.max_contact_speed_m_s == 0.5
    assert not out.passed
    face = region_outcome("face", 0.0, 0.0, [], link).to_json()
    assert face["energy_ratio"] is None and face["contact_not_permitted"] is True
    assert region_outcome("hand", 0.1, 0.3, point, None).geometric_contacts is None


# ---------------------------------------------------------------------------------------------
# Steps outside the safe set S


@pytest.fixture(scope="module")
def safety():  # type: ignore[no-untyped-def]
    from isocert.model.build import load_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.scenario import make_filter

    cell = load_cell(PAPER)
    return make_filter(
        cell, 15.0, enabled=True, solver="daqp", cache=CoveringCache(cell.spec.safety.ellipses)
    )


def test_safe_set_violations_flag_exactly_the_steps_outside_s(safety) -> None:  # type: ignore[no-untyped-def]
    v_pfl = float(safety.pairs.v_pfl[0])
    assert v_pfl == pytest.approx(60.0 / math.sqrt(40000.0 / (1 / 2 + 1 / 10)), rel=1e-12)
    a_max, v_max = 2.0, 1.0
    d_max = safety.safe_set(0, v_max, a_max).d_max
    assert d_max == 1.5 * v_max**2 / (2 * a_max)  # the default artificial edge

    def bound(d: float) -> float:  # the paper's B(d), written out: v* = 0, cap v_max
        return max(v_pfl, min(v_max, math.sqrt(2.0 * a_max * max(d, 0.0))))

    states = [  # (d m, v_rel m/s, outside S?, active?)
        (0.08, -0.56, False, True),  # B(0.08) = sqrt(0.32) = 0.5657
        (0.08, -0.57, True, True),
        (0.30, -0.99, False, True),  # capped at v_max = 1
        (0.30, -1.01, True, True),
        (0.0, -0.23, False, True),  # at contact the edge is v_PFL = 0.2324
        (0.0, -0.24, True, True),
        (-0.01, -0.20, False, True),  # penetration: same edge
        (-0.01, -0.30, True, True),
        (0.20, 3.0, False, True),  # separating fast: never outside
        (d_max + 0.01, -10.0, False, False),  # beyond d_max: inactive, not flagged
    ]
    T = len(states)
    log = _log(T, dt=0.002)
    log.d[:, 0] = [s[0] for s in states]
    log.v_rel[:, 0] = [s[1] for s in states]
    log.v_max[:] = v_max
    log.a_max[:] = a_max
    outside, margin, active = safe_set_violations(log, safety)
    assert outside[:, 0].tolist() == [s[2] for s in states]
    assert active[:, 0].tolist() == [s[3] for s in states]
    for k, (d, v, _, act) in enumerate(states):
        if act:
            assert margin[k, 0] == pytest.approx(v + bound(d), abs=1e-12)
        else:
            assert margin[k, 0] == math.inf
    inv = invariance(log, outside, margin, active)
    assert inv.steps_outside_safe_set == 4
    assert inv.first_outside_safe_set_s == log.t[1]
    assert inv.worst_safe_set_margin_m_s == pytest.approx(-0.30 + v_pfl, abs=1e-12)


def test_invariance_counts_the_controllers_own_flags() -> None:
    log = _log(6, dt=0.25)
    log.active[[1, 2, 3], 0] = True
    log.h[:, 0] = [9.0, 0.5, -0.25, 0.125, -4.0, 9.0]  # -4 is not active: not h_min
    log.fallback[[2, 3]] = True
    log.fallback_reason[2] = "infeasible"
    log.fallback_reason[3] = "lookahead"
    log.infeasible[2] = True
    log.outside_covering[[0, 5]] = True
    none = np.zeros((6, 1), dtype=bool)
    inv = invariance(log, none, np.full((6, 1), np.inf), none)
    assert inv.h_min == -0.25
    assert (inv.active_steps, inv.fallback_steps, inv.infeasible_steps) == (3, 2, 1)
    assert inv.steps_outside_covering == 2
    assert inv.fallback_reasons == {"infeasible": 1, "lookahead": 1}
    assert (inv.steps_outside_safe_set, inv.first_outside_safe_set_s) == (0, None)
    assert inv.worst_safe_set_margin_m_s is None


# ---------------------------------------------------------------------------------------------
# Task progress

A, B, C = (0.0, 0.0, 0.0), (0.4, 0.0, 0.0), (0.4, 0.4, 0.0)
TARGETS = np.array([B, C, A])  # a closed cycle from A: A -> B -> C -> A


def _path(*points: tuple[float, float, float], per_leg: int = 20) -> np.ndarray:
    out = [np.asarray(points[0], dtype=float)[None]]
    for a, b in itertools.pairwise(points):
        s = np.linspace(0.0, 1.0, per_leg + 1)[1:, None]
        out.append(np.asarray(a) + s * (np.asarray(b) - np.asarray(a)))
    return np.concatenate(out)


def test_task_progress_of_a_robot_that_never_moves_is_zero() -> None:
    assert waypoint_tolerance(TARGETS) == pytest.approx(0.1)  # min(0.25 * 0.4, 0.1)
    prog = task_progress(np.tile(A, (100, 1)), TARGETS)
    assert (prog.reached, prog.targets, prog.complete, prog.path_length_m) == (0, 3, False, 0.0)
    # a closed task ends where it starts: standing there reaches none of its targets
    assert task_progress(np.tile(A, (5, 1)), np.array([B, A])).reached == 0


def test_task_progress_stopping_at_the_second_waypoint() -> None:
    prog = task_progress(_path(A, B, C, C), TARGETS)
    assert (prog.reached, prog.complete) == (2, False)
    assert prog.path_length_m == pytest.approx(0.8, abs=1e-12)
    assert prog.to_json()["targets_reached"] == 2


def test_task_progress_of_the_whole_task_and_of_targets_out_of_order() -> None:
    prog = task_progress(_path(A, B, C, A), TARGETS)
    assert (prog.reached, prog.targets, prog.complete) == (3, 3, True)
    assert prog.path_length_m == pytest.approx(0.8 + 0.4 * math.sqrt(2), abs=1e-12)
    assert prog.worst_miss_m == pytest.approx(0.0, abs=1e-12)
    # C before B: B is reached, then C is never reached after it
    assert task_progress(_path(A, C, B, A), TARGETS).reached == 1
    # a path deflected 5 cm around a person still reaches every target (tolerance 0.1 m)
    off = _path(A, (0.2, 0.05, 0.0), B, C, A)
    assert task_progress(off, TARGETS).complete
    # one that stops 0.11 m short of C does not
    short = _path(A, B, (0.4, 0.29, 0.0))
    assert task_progress(short, TARGETS).reached == 1


# ---------------------------------------------------------------------------------------------
# Human motion: tracking gaps in the active window, implausible speed


def _human(
    T: int, dt: float, names: tuple[str, ...] = ("hand",), speed: float = 0.0
) -> HumanSamples:
    t = np.arange(T) * dt
    P = len(names)
    vel = np.zeros((T, P, 3))
    vel[:, :, 0] = speed
    pos = np.cumsum(vel, axis=0) * dt
    return HumanSamples(
        t=t,
        names=names,
        position=pos,
        velocity=vel,
        acceleration=np.zeros((T, P, 3)),
        valid=np.ones((T, P), dtype=bool),
        gaps=tuple(GapReport(n) for n in names),
        source="test",
    )


def _with(h: HumanSamples, **fields: np.ndarray) -> HumanSamples:
    data = {k: getattr(h, k) for k in ("t", "names", "position", "velocity", "acceleration")}
    data |= {"valid": h.valid, "gaps": h.gaps, "source": h.source} | fields
    return HumanSamples(**data)


def test_gaps_in_window_names_only_gaps_that_overlap_active_steps() -> None:
    T, dt = 20, 0.25
    h = _human(T, dt, names=("hand", "arm"))
    valid = np.ones((T, 2), dtype=bool)
    valid[2:5, 0] = False  # before the filter is active: not reported
    valid[8:14, 0] = False  # overlaps active steps 10..11
    valid[15:17, 1] = False  # overlaps active step 16
    h = _with(h, valid=valid)
    active = np.zeros((T, 3), dtype=bool)
    active[10:12, 0] = True
    active[16, 2] = True
    gaps = gaps_in_window(h, h.t, active)
    assert [(g.region, g.start_s, g.end_s, g.active_overlap_s) for g in gaps] == [
        ("hand", 2.0, 3.25, 0.5),
        ("arm", 3.75, 4.0, 0.25),
    ]
    assert gaps_in_window(h, h.t, np.zeros((T, 3), dtype=bool)) == ()
    assert gaps_in_window(_human(T, dt), h.t, active) == ()


def test_human_speeds_flags_implausible_and_non_finite_motion() -> None:
    T, dt = 200, 0.002
    (fast,) = human_speeds(_human(T, dt, speed=1.6e8))
    assert fast.implausible and fast.peak_speed_m_s == 1.6e8
    assert fast.longest_above_limit_s == T * dt
    (walk,) = human_speeds(_human(T, dt, speed=2.0))
    assert not walk.implausible and walk.peak_speed_m_s == 2.0
    assert walk.longest_above_limit_s == 0.0
    h = _human(T, dt, speed=1.0)
    vel = np.array(h.velocity)
    vel[20:120, 0, 1] = np.nan
    with pytest.raises(ModelError, match="velocity of point 'hand' is not finite"):
        _with(h, velocity=vel)  # refused where samples are built; the check holds on its own:
    raw = SimpleNamespace(names=h.names, dt=dt, velocity=vel)
    (nan,) = human_speeds(raw)  # type: ignore[arg-type]
    assert nan.implausible and nan.peak_speed_m_s == 1.0
    assert nan.longest_above_limit_s == 100 * dt
    assert nan.to_json()["limit_m_s"] == IMPLAUSIBLE_HUMAN_SPEED_M_S == 5.0


@pytest.mark.parametrize(("steps", "implausible"), [(50, False), (51, True)])
def test_human_speed_above_the_limit_must_last_longer_than_a_tenth_of_a_second(
    steps: int, implausible: bool
) -> None:
    T, dt = 200, 0.002
    h = _human(T, dt, speed=1.0)
    vel = np.array(h.velocity)
    vel[30 : 30 + steps, 0, 0] = 5.01
    vel[150:160, 0, 2] = -6.0  # a shorter burst elsewhere does not add up with it
    (s,) = human_speeds(_with(h, velocity=vel))
    assert s.implausible is implausible
    assert s.peak_speed_m_s == pytest.approx(math.hypot(1.0, 6.0))
    assert s.longest_above_limit_s == steps * dt


# ---------------------------------------------------------------------------------------------
# What the checks write into results.json (the verdict reads these keys)


def test_contact_and_region_records_carry_every_field_the_verdict_reads() -> None:
    c = Contact(1, 0.5, 0.25, 1.5, 2.25, "hand", "tool0", at_start=True)
    assert c.to_json(("tool0:arm", "tool0:hand")) == {
        "region": "hand",
        "robot_part": "tool0",
        "kind": "control_point",
        "pair": "tool0:hand",
        "start_s": 0.5,
        "duration_s": 0.25,
        "speed_m_s": 1.5,
        "energy_J": 2.25,
        "sustained": True,
        "at_start": True,
        "impact_s": 0.0,
        "robot_speed_m_s": None,
        "person_speed_m_s": None,
        "robot_energy_J": None,
        "driver": None,
    }
    link = Contact(-1, 0.5, 0.1, 1.0, 0.5, "hand", "forearm_link", LINK)
    assert link.to_json(("tool0:hand",))["pair"] is None
    assert link.to_json()["sustained"] is False
    out = region_outcome("hand", 1.0, 2.0, [c], [link])
    assert out.to_json() == {
        "id": "hand",
        "worst_contact_energy_J": 2.25,
        "e_max_J": 1.0,
        "energy_ratio": 2.25,
        "contact_not_permitted": False,
        "max_contact_speed_m_s": 1.5,
        "v_pfl_m_s": 2.0,
        "contacts": 2,
        "control_point_contacts": 1,
        "geometric_contacts": 1,
        "worst_geometric_contact_energy_J": 0.5,
        "worst_contact_part": "tool0",
    }
    assert out.passed is False
    assert region_outcome("hand", 2.25, 2.0, [c], []).passed is True  # E = E_max passes
    empty = region_outcome("hand", 1.0, 2.0, [], [])
    assert (empty.worst_contact_energy_J, empty.worst_contact_part, empty.contacts) == (
        0.0,
        None,
        0,
    )
    assert (empty.max_contact_speed_m_s, empty.worst_geometric_energy_J) == (0.0, 0.0)


def test_energy_ratio_has_no_infinity() -> None:
    assert energy_ratio_or_none(0.5, 2.0) == 0.25
    assert energy_ratio_or_none(0.0, 0.0) == 0.0
    assert energy_ratio_or_none(1e-12, 0.0) is None  # no contact permitted: no finite ratio
    assert energy_ratio_or_none(0.0, 2.0) == 0.0


def test_invariance_to_json_and_the_record_of_task_gaps_and_speed() -> None:
    log = _log(3, dt=0.5)
    log.active[1, 0] = True
    log.h[1, 0] = 0.25
    outside = np.array([[False], [True], [False]])
    margin = np.array([[np.inf], [-0.5], [np.inf]])
    inv = invariance(log, outside, margin, outside)
    assert inv.to_json() == {
        "h_min": 0.25,
        "steps_outside_covering": 0,
        "steps_outside_safe_set": 1,
        "first_outside_safe_set_s": 0.5,
        "worst_safe_set_margin_m_s": -0.5,
        "infeasible_steps": 0,
        "fallback_steps": 0,
        "fallback_reasons": {},
        "active_steps": 1,
        "a_max_clipped_steps": 0,
    }
    prog = task_progress(_path(A, B, C, A), TARGETS)
    assert prog.to_json() == {
        "targets_reached": 3,
        "targets": 3,
        "complete": True,
        "path_length_m": prog.path_length_m,
        "waypoint_tolerance_m": 0.1,
        "worst_waypoint_miss_m": prog.worst_miss_m,
    }
    gap = GapOverlap("hand", 1.0, 2.0, 0.5)
    assert gap.to_json() == {
        "region": "hand",
        "start_s": 1.0,
        "end_s": 2.0,
        "active_overlap_s": 0.5,
    }
    (speed,) = human_speeds(_human(100, 0.002, speed=6.0))
    assert speed.to_json() == {
        "region": "hand",
        "peak_speed_m_s": 6.0,
        "longest_above_limit_s": 0.2,
        "limit_m_s": 5.0,
        "implausible": True,
    }


def test_path_deviation_is_the_distance_to_the_nearest_nominal_point() -> None:
    nominal = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    executed = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [2.0, 0.0, 0.25]])
    worst, rms = path_deviation(executed, nominal)
    assert worst == 0.5
    assert rms == pytest.approx(math.sqrt((0.25 + 0.0625) / 3), abs=1e-15)
    assert path_deviation(np.zeros((0, 3)), nominal) == (0.0, 0.0)


def test_waypoint_tolerance_is_a_quarter_of_the_shortest_step_at_most_10_cm() -> None:
    assert waypoint_tolerance(np.array([A, (0.2, 0.0, 0.0), (0.2, 1.0, 0.0)])) == 0.05
    assert waypoint_tolerance(np.array([A, B, C])) == 0.1
    assert waypoint_tolerance(np.array([A, (4.0, 0.0, 0.0)])) == 0.1  # capped
    assert waypoint_tolerance(np.array([A, A])) == 0.0  # no step: nothing to scale by


# ---------------------------------------------------------------------------------------------
# Edges found by mutation testing (docs/mutation.md): boundaries, degenerate logs, order


def test_safe_set_edges_exactly_on_the_boundary_are_inside(safety) -> None:  # type: ignore[no-untyped-def]
    v_pfl = float(safety.pairs.v_pfl[0])
    d_max = safety.safe_set(0, 1.0, 2.0).d_max
    states = [  # (d, v, outside, active)
        (d_max + 0.01, -10.0, False, False),  # an inactive step does not end the pair's check
        (0.0, -v_pfl, False, True),  # exactly on the edge v = -B(0) = -v_PFL: inside
        (0.30, -1.0, False, True),  # exactly on the cap: inside
        (d_max, -10.0, True, True),  # d = d_max is still active
    ]
    log = _log(len(states), dt=0.002)
    log.d[:, 0] = [s[0] for s in states]
    log.v_rel[:, 0] = [s[1] for s in states]
    log.v_max[:] = 1.0
    log.a_max[:] = 2.0
    outside, _, active = safe_set_violations(log, safety)
    assert outside[:, 0].tolist() == [s[2] for s in states]
    assert active[:, 0].tolist() == [s[3] for s in states]
    assert outside.dtype == np.bool_


def test_one_step_logs_give_a_contact_of_unknown_duration() -> None:
    log = _log(1)
    log.d[0, 0] = -0.01
    log.v_rel[0, 0] = -0.5
    (c,) = contacts(log, np.array([2.0]))
    assert (c.start_s, c.duration_s, c.speed_m_s, c.at_start) == (0.0, 0.0, 0.5, True)
    assert (c.region, c.robot_part) == ("", "")  # no names given: none invented
    log.extra = {"geom_link_d.hand@forearm_link": np.array([-0.01])}
    (g,) = geometric_contacts(log, "hand", 1.0) or []
    assert (g.duration_s, g.speed_m_s, g.at_start) == (0.0, 0.0, True)


def test_invariance_of_a_log_without_pairs() -> None:
    log = _log(4, P=0)
    none = np.zeros((4, 0), dtype=bool)
    inv = invariance(log, none, np.zeros((4, 0)), none)
    assert (inv.h_min, inv.active_steps, inv.steps_outside_safe_set) == (None, 0, 0)
    assert inv.worst_safe_set_margin_m_s is None


def test_task_progress_keeps_the_order_over_three_targets_and_the_first_visit_only() -> None:
    # targets B, A, C: a path A -> C -> B -> A reaches B, then A, but C only before B
    assert task_progress(_path(A, C, B, A), np.array([B, A, C])).reached == 2
    # one sample per target, exactly on it
    sparse = task_progress(np.array([A, B, C, A]), TARGETS)
    assert (sparse.reached, sparse.worst_miss_m) == (3, 0.0)
    # exactly at the tolerance counts as reached
    at_tol = task_progress(np.array([A, (0.4, 0.1, 0.0), A]), np.array([B, A]))
    assert (at_tol.tolerance_m, at_tol.reached) == (0.1, 2)
    # the miss is the closest approach of the visit that reached it, not of a later one
    near_b = (0.4, 0.05, 0.0)
    two = task_progress(_path(A, near_b, A, B, A), np.array([B, A, B, A]))
    assert (two.reached, two.worst_miss_m) == (4, pytest.approx(0.05, abs=1e-12))
    part = task_progress(_path(A, near_b, C, C), TARGETS)
    assert (part.reached, part.tolerance_m) == (2, pytest.approx(0.1))
    assert part.worst_miss_m == pytest.approx(0.05, abs=1e-12)


def test_waypoint_tolerance_ignores_repeated_waypoints() -> None:
    assert waypoint_tolerance(np.array([A, B, B, A])) == 0.1  # a dwell does not shrink it


def test_gaps_past_the_end_of_the_run_and_in_a_later_region() -> None:
    T, dt = 20, 0.25
    h = _human(T, dt, names=("hand", "arm"))
    valid = np.ones((T, 2), dtype=bool)
    valid[8:16, 1] = False  # only the second region; runs past the run's last step (9)
    h = _with(h, valid=valid)
    t = h.t[:10]  # the run stopped early: the samples cover a longer horizon
    active = np.ones((10, 1), dtype=bool)
    (gap,) = gaps_in_window(h, t, active)
    assert (gap.region, gap.start_s, gap.end_s, gap.active_overlap_s) == ("arm", 2.0, 2.25, 0.5)
    assert gaps_in_window(h, t, np.zeros((10, 0), dtype=bool)) == ()  # no pairs: never active
    one = gaps_in_window(h, t[:1], np.ones((1, 1), dtype=bool))
    assert one == ()  # step 0 is tracked
    valid[0, 0] = False
    first = gaps_in_window(_with(h, valid=valid), t[:1], np.ones((1, 1), dtype=bool))
    assert [(g.region, g.start_s, g.end_s) for g in first] == [("hand", 0.0, 0.0)]


def test_human_speed_exactly_at_the_limit_is_plausible_and_all_nan_has_no_peak() -> None:
    (at,) = human_speeds(_human(200, 0.002, speed=IMPLAUSIBLE_HUMAN_SPEED_M_S))
    assert (at.implausible, at.longest_above_limit_s, at.peak_speed_m_s) == (False, 0.0, 5.0)
    vel = np.full((100, 1, 3), np.nan)
    (nan,) = human_speeds(SimpleNamespace(names=("hand",), dt=0.002, velocity=vel))  # type: ignore[arg-type]
    assert (nan.implausible, nan.peak_speed_m_s) == (True, 0.0)
    assert nan.longest_above_limit_s == 100 * 0.002


def test_small_cases_left_by_mutation_testing() -> None:
    c = Contact(0, 0.0, 0.0, 0.0, 0.0, "hand", "tool0")
    assert c.to_json(("tool0:hand",))["pair"] == "tool0:hand"  # the first pair is named
    assert Contact(1, 0.0, 0.0, 0.0, 0.0).to_json(("tool0:hand",))["pair"] is None
    # a run that starts on its first target
    assert task_progress(np.array([B, A]), np.array([B, A])).reached == 2
    # one and two executed samples
    assert task_progress(np.array([A]), TARGETS).path_length_m == 0.0
    assert task_progress(np.array([A, B]), TARGETS).path_length_m == pytest.approx(0.4)
    # the tolerance is measured between waypoints, not between coordinates
    one_step = np.array([A, (0.1, 0.1, 0.1)])
    assert waypoint_tolerance(one_step) == pytest.approx(0.25 * math.sqrt(0.03))
    # a two-step log has a period
    log = _log(2, dt=0.25)
    log.d[:, 0] = [0.5, -0.25]
    log.v_rel[:, 0] = [-1.0, -1.0]
    (two,) = contacts(log, np.array([1.0]))
    assert (two.start_s, two.duration_s, two.speed_m_s) == (0.25, 0.25, 1.0)


def test_a_contact_with_an_unknown_speed_is_refused_not_zero() -> None:
    """Fail closed: a NaN in the distance rate during a contact cannot count as 0 J."""
    from isocert.errors import ModelError

    log = _log(6, 1)
    log.extra = {"geom_link_d.hand@forearm_link": np.array([0.2, 0.1, np.nan, -0.01, 0.1, 0.2])}
    with pytest.raises(ModelError, match="non-finite approach speed"):
        geometric_contacts(log, "hand", 1.0)
