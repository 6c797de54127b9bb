"""Who moved into whom (issue 19): the robot's and the person's share of each contact, and
stress samples drawn inside the declared human bound, none starting in contact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from isocert.evidence.checks import ATTRIBUTION_FRACTION, attribute
from isocert.jobs.simulate import simulate_cell
from isocert.jobs.stress import StressSettings, draw_variants
from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.loop import KinematicPlant
from isocert.sim.scenario import human_motion

REPO = Path(__file__).resolve().parents[1]


def test_attribution_rule() -> None:
    assert attribute(1.0, 1.0, 0.0) == "robot-driven"
    assert attribute(1.0, 1.0 - ATTRIBUTION_FRACTION, ATTRIBUTION_FRACTION) == "robot-driven"
    assert attribute(1.0, 0.7, 0.3) == "shared"
    assert attribute(1.0, ATTRIBUTION_FRACTION, 1.0 - ATTRIBUTION_FRACTION) == "person-driven"
    assert attribute(1.0, -0.2, 1.2) == "person-driven"  # the robot was retreating
    assert attribute(0.0, 0.0, 0.0) == "no approach"


def _cell(tmp_path: Path, name: str, **motion: object) -> Path:
    data = yaml.safe_load((REPO / "tests" / "data" / "cells" / f"{name}.yaml").read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["nominal"]
    data["human"]["motion"] |= motion
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_robot_link_running_into_a_static_hand_is_robot_driven(tmp_path: Path) -> None:
    cell = load_cell(_cell(tmp_path, "static_hand_forearm"))
    result = simulate_cell(cell, duration_s=4.5, cache=CoveringCache(cell.spec.safety.ellipses))
    (run,) = result.runs
    links = [c for c in run.contacts if c.kind == "link"]
    assert links, "the forearm sweeps through the hand"
    for c in links:
        assert c.driver == "robot-driven"
        assert c.person_speed_m_s == pytest.approx(0.0, abs=1e-9)  # the hand does not move
        assert c.robot_speed_m_s == pytest.approx(c.speed_m_s, abs=1e-9)
        assert c.robot_energy_J == pytest.approx(c.energy_J, rel=1e-9)
    event = run.to_json()["contact_events"][0]
    assert {"robot_speed_m_s", "person_speed_m_s", "driver"} <= set(event)


def test_a_person_walking_into_a_robot_at_rest_is_person_driven(tmp_path: Path) -> None:
    """The task point rests at its first waypoint for the first 2 s (dwell); a hand moves
    straight into it (0.5 m in 2 s): the point-model contact is person-driven."""
    data = yaml.safe_load((REPO / "cells" / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["nominal"]
    data["task"]["dwell"] = 2.0
    start = data["task"]["waypoints"][0]
    data["human"]["motion"] = {
        "type": "approach_retreat",
        "start": [start[0] + 0.4, start[1], start[2]],
        "end": [start[0] - 0.1, start[1], start[2]],
        "t_move": 2.0,
    }
    path = tmp_path / "walk_in.yaml"
    path.write_text(yaml.safe_dump(data))
    cell = load_cell(path)
    result = simulate_cell(
        cell, duration_s=1.8, cache=CoveringCache(cell.spec.safety.ellipses),
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )  # fmt: skip
    points = [c for c in result.runs[0].contacts if c.kind == "control_point"]
    assert points and points[0].driver == "person-driven"
    assert (points[0].person_speed_m_s or 0.0) > 0.1
    assert abs(points[0].robot_speed_m_s or 0.0) < 0.05
    shares = (points[0].person_speed_m_s or 0.0) + (points[0].robot_speed_m_s or 0.0)
    assert shares == pytest.approx(points[0].speed_m_s, abs=1e-6)


@pytest.mark.parametrize("beyond", [False, True])
def test_stress_draws_inside_the_bound_and_never_start_in_contact(beyond: bool) -> None:
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    bound = cell.spec.human.max_speed
    settings = StressSettings(
        samples=200, seed=11, gammas=(15.0,), duration_s=5.0, human_max_speed_m_s=bound,
        human_max_acceleration_m_s2=cell.spec.human.max_acceleration, beyond_bound=beyond,
    )  # fmt: skip
    variants = draw_variants(cell, settings)
    speeds = [v["human"]["motion"]["v_max"] for _, _, v in variants]
    if beyond:
        assert any(s > bound for s in speeds) and any(s <= bound for s in speeds)
    else:
        assert max(speeds) <= bound
    # independently of the draw's own test: the true motion at t = 0 (the simulator's path)
    kin = cell.robot.point_kinematics(
        cell.initial_q, np.zeros(cell.robot.n), [c.frame_id for c in cell.control_points]
    )
    from dataclasses import replace

    from isocert.model.cell import parse_cell

    for seed, _, variant in variants:
        v = replace(cell, spec=parse_cell(variant, str(cell.path)))
        truth, _ = human_motion(v, 0.01, seed)
        for c, point in enumerate(cell.control_points):
            for region in cell.regions:
                x = truth.position[0, truth.names.index(region.id)]
                gap = np.linalg.norm(kin.position[c] - x) - point.radius_m - region.radius_m
                assert gap >= settings.start_clearance_m - 1e-12, (seed, gap)


def test_time_series_carry_both_components_and_they_add_up(tmp_path: Path) -> None:
    import csv

    from isocert.jobs.simulate import write_results

    data = yaml.safe_load((REPO / "cells" / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str(REPO / "cells" / "robots" / "ur5.urdf")
    data["sim"]["methods"] = ["zcbf"]
    path = tmp_path / "paper.yaml"
    path.write_text(yaml.safe_dump(data))
    cell = load_cell(path)
    result = simulate_cell(
        cell, gammas=[15.0], duration_s=1.0, cache=CoveringCache(cell.spec.safety.ellipses),
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )  # fmt: skip
    write_results(result, tmp_path / "out")
    with (tmp_path / "out" / "zcbf_gamma15" / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))
    head, table = rows[0], np.array(rows[1:], dtype=float)
    pair = cell.pair_names[0]
    robot = table[:, head.index(f"{pair}.v_robot_toward")]
    person = table[:, head.index(f"{pair}.v_person_toward")]
    v_rel = table[:, head.index(f"{pair}.v_rel")]
    np.testing.assert_allclose(robot + person, -v_rel, atol=2e-9)  # CSV rounds to 1e-9
    assert np.abs(person).max() > 0.1 and np.abs(robot).max() > 0.1  # both move here
