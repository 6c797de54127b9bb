"""The files of ``isocert simulate``: ``results.json`` and one ``<run>/timeseries.csv`` per run.

Written atomically from a ``SimulationResult`` (``isocert.jobs.simulate``); the CSV holds the
time series of a run (joints, task point, per pair d, v_rel, h, v_pfl, v_max, a_max, active,
the flags, PyBullet distances, the TRUE human motion, and who moves into whom per pair).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from isocert.files import atomic_open, atomic_write
from isocert.human import HumanSamples
from isocert.jobs.float_text import csv_table
from isocert.model.build import Cell
from isocert.sim.loop import LINK_NORMAL_PREFIX, RunLog

if TYPE_CHECKING:
    from isocert.jobs.simulate import RunResult, SimulationResult


def write_results(
    result: SimulationResult, out: Path, meta: dict[str, Any] | None = None
) -> list[Path]:
    """Write results.json and <run>/timeseries.csv under ``out``, each atomically.

    ``meta`` (e.g. ``created``, ``command``) is merged into the top level of results.json.
    """
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_json() | (meta or {})
    written = [atomic_write(out / "results.json", json.dumps(data, indent=2, allow_nan=False))]
    for r in result.runs:
        folder = out / r.name
        folder.mkdir(exist_ok=True)
        # formatted in the run's worker when simulate_cell was asked to (prepare_files)
        text = r.timeseries
        if text is None:
            text = timeseries_csv(result.cell, result.human, r)
        with atomic_open(folder / "timeseries.csv", "w", newline="") as fh:
            fh.write(text)
        written.append(folder / "timeseries.csv")
    return written


def timeseries_csv(cell: Cell, human: HumanSamples, r: RunResult) -> str:
    """The text of ``r``'s ``timeseries.csv`` (header, then one row per step; see the
    module docstring), with the TRUE human motion ``human`` and who moves into whom."""
    true_xyz = {g.id: human.position[:, human.names.index(g.id)] for g in cell.regions}
    shares = approach_components(cell, r.log, human)
    return _timeseries_text(r, cell.pair_names, cell.robot.joint_names, true_xyz, shares)


def cell_summary(cell: Cell) -> dict[str, Any]:
    """What a report needs to identify the cell: robot, URDF and its hash, masses, points."""
    r = cell.spec.robot
    return {
        "name": cell.spec.name,
        "description": cell.spec.description,
        "path": str(cell.path),
        "sha256": hashlib.sha256(cell.path.read_bytes()).hexdigest(),
        "urdf": str(cell.urdf_path),
        "urdf_sha256": hashlib.sha256(cell.urdf_path.read_bytes()).hexdigest(),
        "joints": list(cell.robot.joint_names),
        "payload_kg": r.payload,
        "moving_mass_kg": cell.moving_mass_kg,
        "robot_mass_kg": cell.robot_mass_kg,
        "robot_mass_source": cell.robot_mass_source,
        "joint_velocity_limit_rad_s": cell.qdot_max.tolist(),
        "joint_acceleration_limit_rad_s2": cell.qddot_max.tolist(),
        "control_points": [{"frame": c.frame, "radius_m": c.radius_m} for c in cell.control_points],
        "regions": [{"id": g.id, "radius_m": g.radius_m} for g in cell.regions],
    }


def approach_components(
    cell: Cell, log: RunLog, human: HumanSamples
) -> tuple[np.ndarray, np.ndarray]:
    """Per step and pair, (T, P) m/s each: the robot point's velocity toward the person
    (-u . v_e) and the person's toward the robot point (u . v_h), u from the person's centre
    to the robot point (TRUE motion); their sum is the approach speed -v_rel.

    The control points' kinematics are those the loop logged (``RunLog.point_position``,
    ``point_velocity``) when it computed them for exactly the control points' frames, else
    computed again; the dot products go through NumPy's dot of two 3-vectors either way
    (``np.vecdot`` applies it row by row), so both give the numbers of a per-step loop."""
    T, P = log.d.shape
    robot, person = np.zeros((T, P)), np.zeros((T, P))
    if T == 0 or P == 0:
        return robot, person
    ids = tuple(c.frame_id for c in cell.control_points)
    R = len(cell.regions)
    h_idx = [human.names.index(g.id) for g in cell.regions]
    logged = log.frame_ids == ids and log.point_position.shape[:2] == (T, len(ids))
    vecdot = getattr(np, "vecdot", None)  # NumPy >= 2
    if not logged or vecdot is None:
        return _approach_by_step(cell, log, human, ids, h_idx, logged)
    for p in range(P):
        c, r = divmod(p, R)
        dx = log.point_position[:, c] - human.position[:T, h_idx[r]]  # (T, 3)
        rho = np.sqrt(vecdot(dx, dx))
        ok = rho >= 1e-9  # coincident centres: no direction, no share
        u = dx[ok] / rho[ok][:, None]
        robot[ok, p] = -vecdot(u, log.point_velocity[:, c][ok])
        person[ok, p] = vecdot(u, human.velocity[:T, h_idx[r]][ok])
    return robot, person


def _approach_by_step(
    cell: Cell,
    log: RunLog,
    human: HumanSamples,
    ids: tuple[int, ...],
    h_idx: list[int],
    logged: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """``approach_components`` one step at a time (the reference; NumPy < 2)."""
    T, P = log.d.shape
    R = len(cell.regions)
    robot, person = np.zeros((T, P)), np.zeros((T, P))
    for k in range(T):
        if logged:
            position, velocity = log.point_position[k], log.point_velocity[k]
        else:
            kin = cell.robot.point_kinematics(log.q[k], log.qdot[k], ids)
            position, velocity = kin.position, kin.velocity
        for p in range(P):
            c, r = divmod(p, R)
            dx = position[c] - human.position[k, h_idx[r]]
            rho = float(np.linalg.norm(dx))
            if rho < 1e-9:  # coincident centres: no direction, no share
                continue
            u = dx / rho
            robot[k, p] = -float(u @ velocity[c])
            person[k, p] = float(u @ human.velocity[k, h_idx[r]])
    return robot, person


def _timeseries_text(
    r: RunResult,
    pairs: Sequence[str],
    joints: Sequence[str],
    human_xyz: dict[str, np.ndarray],
    shares: tuple[np.ndarray, np.ndarray] | None = None,
) -> str:
    log = r.log
    header = (
        ["t"]
        + [f"q.{j}" for j in joints]
        + [f"qdot.{j}" for j in joints]
        + ["x_e.x", "x_e.y", "x_e.z"]
    )
    header += ["x_ref.x", "x_ref.y", "x_ref.z", "x_nom.x", "x_nom.y", "x_nom.z"]
    for pair in pairs:
        header += [f"{pair}.{k}" for k in ("d", "v_rel", "h", "v_pfl", "v_max", "a_max", "active")]
    header += ["fallback", "infeasible", "outside_covering", "ssm_stop"]
    T, P = log.d.shape
    cols = [log.t[:, None], log.q, log.qdot, log.x_task, log.x_ref, log.x_nominal]
    per_pair = []
    for p in range(P):
        per_pair += [
            log.d[:, p : p + 1],
            log.v_rel[:, p : p + 1],
            log.h[:, p : p + 1],
            np.full((T, 1), r.v_pfl[p]),
            log.v_max[:, p : p + 1],
            log.a_max[:, p : p + 1],
            log.active[:, p : p + 1].astype(float),
        ]
    flags = [log.fallback, log.infeasible, log.outside_covering, log.ssm_stop]
    # contact normals stay in memory (they serve the attribution of contacts)
    logged = {k: v for k, v in log.extra.items() if not k.startswith(LINK_NORMAL_PREFIX)}
    header += list(logged)
    extra = [v[:, None] for v in logged.values()]
    for region, xyz in human_xyz.items():  # the TRUE human motion, as the checks see it
        header += [f"human.{region}.{axis}" for axis in "xyz"]
        extra.append(xyz[:T])
    if shares is not None:  # who moves into whom, per pair (m/s, toward each other)
        for p, pair in enumerate(pairs):
            header += [f"{pair}.v_robot_toward", f"{pair}.v_person_toward"]
            extra += [shares[0][:, p : p + 1], shares[1][:, p : p + 1]]
    table = np.hstack(cols + per_pair + [f[:, None].astype(float) for f in flags] + extra)
    buffer = io.StringIO(newline="")
    writer = csv.writer(buffer)
    writer.writerow(header)
    return buffer.getvalue() + csv_rows(np.round(table, 9))


def csv_rows(table: np.ndarray) -> str:
    """The rows ``csv.writer(...).writerows(table.tolist())`` writes for a float table
    (T, C): each value as ``repr`` (what the writer writes for a float, never quoted),
    joined by ``,``, each row ended by CR LF: ``float_text.csv_table``, which writes the
    values rounded to 9 decimals from integers and gives each distinct other value (by its
    bits: 0.0 and -0.0 stay apart) to ``repr`` once."""
    if table.ndim != 2 or table.dtype != np.float64:
        raise ValueError(f"a (T, C) float64 table is needed, got {table.dtype} {table.shape}")
    T, C = int(table.shape[0]), int(table.shape[1])
    if T == 0:
        return ""
    if C == 0:
        return "\r\n" * T  # what the writer writes for an empty row
    return csv_table(table)
