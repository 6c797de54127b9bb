"""The prediction bound of the camera + Kalman estimate (isocert.human.estimate): the true
position lies within ``position_bound`` of the estimate at every tracked step, measured on
the recorded takes of ../shared with the takes' own acceleration bound; a bound that leaves
out the acceleration term or the frame period fails the same measurement."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from isocert.human import HumanSamples, samples
from isocert.human.estimate import kalman_filter, prediction_bound, track
from isocert.model.build import load_cell
from isocert.sim.scenario import motion_source

DATA = Path(__file__).parent / "data" / "cells"
CELLS = Path(__file__).resolve().parents[1] / "cells"
TAKES = ["vicon_hammering.yaml", "vicon_handover.yaml", "vicon_lifting.yaml"]
CAMERAS = [(60.0, 0.002, 0.05), (60.0, 0.002, 0.1), (30.0, 0.005, 0.15), (120.0, 0.0, 0.0)]


@pytest.fixture(scope="module", params=TAKES)
def truth(request: pytest.FixtureRequest, shared_dir: Path) -> HumanSamples:
    cell = load_cell(DATA / request.param)
    return samples(motion_source(cell, 0), 12.0, 0.002)


def _violations(truth: HumanSamples, rate: float, noise: float, latency: float) -> tuple[int, int]:
    a_max = float(np.linalg.norm(truth.acceleration, axis=2).max())
    camera = track(truth, rate_hz=rate, noise_std_m=noise, latency_s=latency, seed=3)
    seen = kalman_filter(truth, camera, max_acceleration=a_max)
    err = np.linalg.norm(truth.position - seen.position, axis=2)
    tracked = truth.valid & seen.valid
    assert seen.position_bound is not None
    return int(np.sum((err > seen.position_bound) & tracked)), int(tracked.sum())


@pytest.mark.parametrize(("rate", "noise", "latency"), CAMERAS)
def test_the_true_position_lies_inside_the_bound_at_every_step(
    truth: HumanSamples, rate: float, noise: float, latency: float
) -> None:
    bad, steps = _violations(truth, rate, noise, latency)
    assert steps > 5000 and bad == 0


def test_the_bound_without_its_acceleration_term_is_violated(shared_dir: Path) -> None:
    cell = load_cell(DATA / "vicon_handover.yaml")
    truth = samples(motion_source(cell, 0), 12.0, 0.002)
    camera = track(truth, rate_hz=60.0, noise_std_m=0.002, latency_s=0.1, seed=3)
    seen = kalman_filter(truth, camera, max_acceleration=0.0)
    err = np.linalg.norm(truth.position - seen.position, axis=2)
    # with A = 0 only the covariance and the estimated acceleration remain: too small
    assert np.sum(err > seen.position_bound) > 100


def test_prediction_bound_formula_and_lost_points() -> None:
    cov = np.zeros((1, 2, 3, 3))
    cov[..., 0, 0], cov[..., 0, 1], cov[..., 1, 1] = 1e-4, 2e-5, 4e-3
    state = np.zeros((1, 2, 3))
    state[..., 2] = [1.0, -3.0]
    tau = np.array([[0.05, 0.05]])
    lost = np.array([[False, True]])
    since = np.array([[0.0, 0.3]])
    got = prediction_bound(cov, state, since, tau, lost, 10.0, 2.0, 1.0 / 60.0)
    var = 1e-4 + 2 * 0.05 * 2e-5 + 0.05**2 * 4e-3
    h = 0.05 + 1.0 / 60.0
    assert got[0, 0] == pytest.approx(4.03 * np.sqrt(var) + 0.5 * h * h * (10.0 + 1.0))
    assert got[0, 1] == pytest.approx(2.0 * (0.3 + 0.05))
    with pytest.raises(Exception, match="max_acceleration"):
        prediction_bound(cov, state, since, tau, lost, float("nan"), 2.0)


def _camera_cell(tmp_path: Path, **sensing: object) -> Path:
    import yaml

    data = yaml.safe_load((CELLS / "ur5_paper.yaml").read_text())
    data["robot"]["urdf"] = str((CELLS / "robots" / "ur5.urdf").resolve())
    data["human"]["sensing"] = {"rate_hz": 60, "noise_std": 0.002, "latency": 0.05} | sensing
    data["sim"]["methods"] = ["zcbf"]
    path = tmp_path / "camera.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_widened_controller_is_the_same_on_both_hot_paths(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The bound changes the radii every step: the compiled step must see the same radii
    as the NumPy reference (a shared array once made them grow step after step)."""
    from isocert.jobs.simulate import simulate_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.loop import KinematicPlant

    cell = load_cell(_camera_cell(tmp_path))
    cache = CoveringCache(cell.spec.safety.ellipses)
    logs = {}
    for path in ("numpy", "fast"):
        monkeypatch.setenv("ISOCERT_HOT_PATH", path)
        result = simulate_cell(
            cell, gammas=[15.0], cache=cache, duration_s=3.0,
            plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
        )  # fmt: skip
        logs[path] = result.runs[0].log
    a, b = logs["fast"], logs["numpy"]
    assert a.steps == b.steps and a.active.any()
    for name in ("x_task", "d", "v_rel", "h"):
        # rtol: the zcbf clock feeds the task point back into the reference (rounding grows)
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-8, atol=1e-9)


def test_the_bound_keeps_the_filter_farther_from_the_estimate(tmp_path: Path) -> None:
    """With the bound the controller keeps the estimated person farther away than
    without it, by at least the smallest bound over the active steps."""
    from isocert.jobs.simulate import simulate_cell
    from isocert.safety.covering import CoveringCache
    from isocert.sim.loop import KinematicPlant

    closest = {}
    for bound in (False, True):
        cell = load_cell(_camera_cell(tmp_path, bound=bound))
        result = simulate_cell(
            cell, gammas=[15.0], cache=CoveringCache(cell.spec.safety.ellipses),
            duration_s=4.0, plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
        )  # fmt: skip
        closest[bound] = float(result.runs[0].log.d.min())  # true distance, true radii
    assert closest[True] > closest[False] + 0.005
