"""The per-step parts the loop, the methods and the files do with fewer Python calls, each
against the straightforward code it replaced, bit for bit, on random and edge inputs:
the CSV rows, SSM's separation test, the nominal PD, the reference memo, the world's
held configuration."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from isocert.jobs.simulate_files import csv_rows
from isocert.methods.base import Sampler
from isocert.methods.ssm import SMALL_P, separation_check, separation_check_numpy
from isocert.sim.control import RefState, cartesian_trajectory, nominal_acceleration

REPO = Path(__file__).resolve().parents[1]
SPECIAL = [0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300, 5e-324, 1e22, 0.1, -1.5, 123456.789]


def _writer(table: np.ndarray) -> str:
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerows(table.tolist())
    return buffer.getvalue()


@pytest.mark.parametrize("shape", [(0, 5), (4, 0), (1, 1), (300, 7)])
def test_csv_rows_are_what_the_csv_writer_writes(shape: tuple[int, int]) -> None:
    rng = np.random.default_rng(3)
    table = rng.normal(size=shape) * 10.0 ** rng.integers(-12, 12, size=shape)
    if table.size:  # repeated values, both zeros, NaN and infinities, rounded values
        table.flat[::3] = rng.choice(SPECIAL, size=table.flat[::3].shape)
        table[:, 0] = np.round(table[:, 0], 9)
    assert csv_rows(table) == _writer(table)
    assert csv_rows(np.round(table, 9)) == _writer(np.round(table, 9))


def test_csv_rows_keep_the_sign_of_zero_apart() -> None:
    table = np.array([[0.0, -0.0], [-0.0, 0.0], [0.0, 0.0]])
    assert csv_rows(table) == "0.0,-0.0\r\n-0.0,0.0\r\n0.0,0.0\r\n" == _writer(table)


def test_csv_rows_refuse_other_tables() -> None:
    with pytest.raises(ValueError, match="float64"):
        csv_rows(np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="float64"):
        csv_rows(np.zeros(3))


@pytest.mark.parametrize("pairs", [1, 2, SMALL_P, SMALL_P + 1, 21])
def test_separation_check_is_the_numpy_test_bit_for_bit(pairs: int) -> None:
    rng = np.random.default_rng(pairs)
    for trial in range(400):
        d = rng.uniform(-0.1, 1.5, pairs)
        v_h = np.full(pairs, 1.6) if trial % 2 else rng.uniform(0.0, 2.0, pairs)
        v_r = np.maximum(rng.normal(0.0, 0.5, pairs), 0.0)
        if trial % 5 == 0:  # ties: the first smallest margin wins
            d[:] = d[0]
            v_r[:] = 0.0
            v_h[:] = v_h[0]
        if trial % 7 == 0:
            v_r[-1] = -0.0
        t_r, t_s, c = 0.102, float(rng.uniform(0.0, 0.3)), 0.35
        got = separation_check(d, v_h, v_r, t_r, t_s, c)
        want = separation_check_numpy(d, v_h, v_r, t_r, t_s, c)
        assert got[:2] == want[:2]
        assert np.array(got[2:]).tobytes() == np.array(want[2:]).tobytes()  # d, S_p


def test_separation_check_with_nan_gives_numpys_argmin() -> None:
    d = np.array([0.5, math.nan, 0.1])
    v = np.zeros(3)
    got = separation_check(d, v, v, 0.1, 0.1, 0.3)
    want = separation_check_numpy(d, v, v, 0.1, 0.1, 0.3)
    assert got[:2] == want[:2] == (1, True)  # the NaN pair is the worst; 0.1 m < S_p
    assert math.isnan(got[2]) and math.isnan(want[2])


def test_separation_check_numpy_is_iso_eq_1() -> None:
    # S_p = v_h (T_r + T_s) + v_r (T_r + T_s / 2) + C: 1.6 * 0.3 + 0.5 * 0.2 + 0.35 = 0.93 m
    worst, stop, d, s_p = separation_check(
        np.array([1.0, 0.9]), np.array([1.6, 1.6]), np.array([0.5, 0.5]), 0.1, 0.2, 0.35
    )
    assert (worst, stop, d) == (1, True, 0.9)
    assert s_p == pytest.approx(0.93, abs=1e-15)


@pytest.mark.parametrize("gains", [(60.0, 20.0), (60, 20), (np.float64(7.3), 0.1)])
def test_nominal_acceleration_is_the_array_expression_bit_for_bit(
    gains: tuple[float, float],
) -> None:
    kp, kd = gains
    rng = np.random.default_rng(5)
    for _ in range(2000):
        r = rng.normal(size=(5, 3)) * rng.choice([1e-4, 1.0, 1e4], size=(5, 1))
        ref = RefState(r[0], r[1], r[2])
        want = ref.acceleration + kd * (ref.velocity - r[4]) + kp * (ref.position - r[3])
        got = nominal_acceleration(r[3], r[4], ref, kp, kd)
        assert got.tobytes() == want.tobytes()


def test_nominal_acceleration_per_axis_gains_still_work() -> None:
    ref = RefState(np.ones(3), np.zeros(3), np.zeros(3))
    out = nominal_acceleration(np.zeros(3), np.zeros(3), ref, np.array([1.0, 2.0, 3.0]), 1.0)
    assert out.tolist() == [1.0, 2.0, 3.0]


def test_sampler_repeats_only_the_same_time() -> None:
    traj = cartesian_trajectory([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]], speed=0.5, acceleration=2.0)
    sample = Sampler(traj)
    a = sample(0.1)
    assert sample(0.1) is a  # the held clock: the same sample
    b = sample(0.2)
    assert b is not a and b.position.tolist() == traj.sample(0.2).position.tolist()
    assert sample(0.0) is not sample(-0.0)  # 0.0 == -0.0, but not the same argument
    for t in np.linspace(-0.5, 2.0, 50):
        assert sample(float(t)).position.tobytes() == traj.sample(float(t)).position.tobytes()
