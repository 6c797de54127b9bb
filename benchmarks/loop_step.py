"""Per-step parts of the control loop and of a stress sample, each against the code it
replaced, in the same process on the same inputs; prints JSON (us a call).

- ``boxes``: ``SafetyFilter.boxes`` compiled (``fastkernels.boxes_kernel``) against
  ``boxes_reference`` (NumPy), on the logged states of the paper cell's SSM run (the SSM
  stop and the PFL cap call it on every step they act);
- ``stopping_time``: ``ssm.stopping_time`` (Python floats) against the NumPy expression;
- ``norm3``: ``methods.base.norm3`` against ``float(np.linalg.norm(v))`` on 3-vectors;
- ``step_state``: building ``StepState`` (a NamedTuple) against a frozen dataclass of the
  same fields;
- ``vicon_take``: reading the Handover take, kept per process, against parsing it;
- ``take_fit``: ``map_segments`` with the kept gap fill and spline against a fresh fit;
- ``held_kinematics``: at a step whose (q, qdot) are the last step's bits, the loop's two
  ``tobytes`` comparisons against ``point_kinematics`` (what the loop no longer repeats);
- ``nominal_acceleration``: the Python-float PD against the array expression it replaced;
- ``separation_check``: SSM's stop test in Python floats against the NumPy one (1 pair);
- ``world_holds``: the world's held configuration as a list against ``np.array_equal``;
- ``approach_components``: from the logged kinematics (``np.vecdot``) against computing
  the kinematics again step by step (``_approach_by_step``), on the SSM and a ZCBF run;
- ``csv_rows``: the time-series rows formatted once per distinct value against
  ``csv.writer.writerows`` (us a table, the SSM run's own table).

Each number is the best of 7 passes over the inputs (the machine is shared); the results of
both sides are compared (``identical``: bit for bit).

    .venv/bin/python benchmarks/loop_step.py
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from isocert.human import recorded
from isocert.human.motion import Placement
from isocert.jobs.simulate import simulate_cell
from isocert.jobs.simulate_files import _approach_by_step, approach_components, csv_rows
from isocert.methods.base import StepState, norm3
from isocert.methods.ssm import separation_check, separation_check_numpy, stopping_time
from isocert.model.build import load_cell
from isocert.safety.covering import CoveringCache
from isocert.sim.control import RefState, nominal_acceleration
from isocert.sim.loop import KinematicPlant
from isocert.sim.plan import RunPlan
from isocert.sim.runtime import tune_malloc

REPO = Path(__file__).resolve().parents[1]
TAKE = REPO / "tests" / "data" / "human_motion" / "handover_frames_951_1150.csv"


@dataclasses.dataclass(frozen=True)
class _FrozenStepState:  # what StepState was
    k: int
    dt: float
    clock: float
    kin: Any
    task_point: int
    q: Any
    qdot: Any
    human: Any
    safety: Any


def _old_nominal_acceleration(
    x: Any, xd: Any, ref: RefState, kp: float, kd: float
) -> Any:  # what nominal_acceleration computed (its checks aside)
    out = ref.acceleration + kd * (ref.velocity - xd) + kp * (ref.position - x)
    if not all(map(math.isfinite, out.tolist())):
        raise ValueError("not finite")
    return out


def _writer_rows(table: Any) -> str:
    buffer = io.StringIO(newline="")
    csv.writer(buffer).writerows(table.tolist())
    return buffer.getvalue()


def _best(fn: Callable[[], Any], calls: int, passes: int = 7) -> float:
    """Best of ``passes`` runs of ``fn`` (which makes ``calls`` calls), us a call."""
    best = float("inf")
    for _ in range(passes):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return round(best / calls * 1e6, 3)


def _pair(new: Callable[[], Any], old: Callable[[], Any], calls: int) -> dict[str, Any]:
    n, o = _best(new, calls), _best(old, calls)
    return {"new_us": n, "old_us": o, "old_over_new": round(o / n, 2)}


def main() -> None:
    tune_malloc()
    cell = load_cell(REPO / "cells" / "ur5_paper.yaml")
    cache = CoveringCache(cell.spec.safety.ellipses)
    plant = lambda c: KinematicPlant(c.spec.controller.dt)  # noqa: E731
    result = simulate_cell(cell, gammas=[15.0], methods=["ssm"], plant_factory=plant, cache=cache)
    log = result.runs[0].log
    rows = np.linspace(0, log.steps - 1, 400).astype(int)
    Q, QD = log.q[rows], log.qdot[rows]
    f = RunPlan.from_cell(cell, cache=cache).make_filter(15.0, enabled=True)
    out: dict[str, Any] = {"cell": "cells/ur5_paper.yaml", "states": len(rows)}

    boxes = [(f.boxes(q, qd), f.boxes_reference(q, qd)) for q, qd in zip(Q, QD, strict=True)]
    out["boxes"] = _pair(
        lambda: [f.boxes(q, qd) for q, qd in zip(Q, QD, strict=True)],
        lambda: [f.boxes_reference(q, qd) for q, qd in zip(Q, QD, strict=True)],
        len(rows),
    ) | {
        "identical": all(
            a[0].tobytes() == b[0].tobytes() and a[1].tobytes() == b[1].tobytes() for a, b in boxes
        )
    }
    amax = np.asarray(cell.qddot_max, dtype=float)
    out["stopping_time"] = _pair(
        lambda: [stopping_time(qd, amax) for qd in QD],
        lambda: [float(np.max(np.abs(qd) / amax)) for qd in QD],
        len(rows),
    ) | {"identical": all(stopping_time(qd, amax) == float(np.max(np.abs(qd) / amax)) for qd in QD)}
    V = log.x_task[rows] - log.x_ref[rows]
    out["norm3"] = _pair(
        lambda: [norm3(v) for v in V], lambda: [float(np.linalg.norm(v)) for v in V], len(rows)
    ) | {"identical": all(norm3(v) == float(np.linalg.norm(v)) for v in V)}
    args = (0, 0.002, 0.0, None, 0, Q[0], QD[0], None, f)
    out["step_state"] = _pair(
        lambda: [StepState(*args) for _ in rows],
        lambda: [_FrozenStepState(*args) for _ in rows],
        len(rows),
    )
    kept = recorded.read_vicon_csv(TAKE)
    out["vicon_take"] = _pair(
        lambda: recorded.read_vicon_csv(TAKE), lambda: recorded.read_vicon_file(TAKE), 1
    ) | {
        "identical": all(
            kept.segments[s].tobytes() == recorded.read_vicon_file(TAKE).segments[s].tobytes()
            for s in kept.segments
        )
    }
    mapping, where = {"arm": "right_hand"}, Placement(offset=(0.5, -0.1, 0.0))

    def fresh() -> Any:
        recorded._FITS.clear()
        return recorded.map_segments(kept, mapping, where)

    fresh()
    out["take_fit"] = _pair(lambda: recorded.map_segments(kept, mapping, where), fresh, 1)
    out.update(_loop_parts(cell, result, log, rows, f))
    print(json.dumps(out, indent=2, allow_nan=False))


def _loop_parts(cell: Any, result: Any, log: Any, rows: Any, f: Any) -> dict[str, Any]:
    """The parts of this session's loop work, each against what it replaced."""
    out: dict[str, Any] = {}
    Q, QD, ids = log.q[rows], log.qdot[rows], log.frame_ids
    last = [(q.tobytes(), qd.tobytes()) for q, qd in zip(Q, QD, strict=True)]
    out["held_kinematics"] = _pair(
        lambda: [
            q.tobytes() != a or qd.tobytes() != b for (a, b), q, qd in zip(last, Q, QD, strict=True)
        ],
        lambda: [cell.robot.point_kinematics(q, qd, ids) for q, qd in zip(Q, QD, strict=True)],
        len(rows),
    )
    X, XD, R = log.x_task[rows], log.point_velocity[rows, 0], log.x_ref[rows]
    refs = [RefState(r, xd, xd) for r, xd in zip(R, XD, strict=True)]
    cases = list(zip(X, XD, refs, strict=True))
    out["nominal_acceleration"] = _pair(
        lambda: [nominal_acceleration(x, xd, r, 60.0, 20.0) for x, xd, r in cases],
        lambda: [_old_nominal_acceleration(x, xd, r, 60.0, 20.0) for x, xd, r in cases],
        len(rows),
    ) | {
        "identical": all(
            nominal_acceleration(x, xd, r, 60.0, 20.0).tobytes()
            == _old_nominal_acceleration(x, xd, r, 60.0, 20.0).tobytes()
            for x, xd, r in cases
        )
    }
    D, vh, vr = log.d[rows], np.full(1, 1.6), np.zeros(1)
    args = [(d, vh, vr, 0.102, 0.05, 0.35) for d in D]
    out["separation_check"] = _pair(
        lambda: [separation_check(*a) for a in args],
        lambda: [separation_check_numpy(*a) for a in args],
        len(rows),
    ) | {"identical": all(separation_check(*a) == separation_check_numpy(*a) for a in args)}
    held = Q[0].tolist()
    out["world_holds"] = _pair(
        lambda: [q.tolist() == held for q in Q],
        lambda: [np.array_equal(Q[0], q) for q in Q],
        len(rows),
    )
    zcbf = simulate_cell(
        cell, gammas=[15.0], methods=["zcbf"], cache=f.cache,
        plant_factory=lambda c: KinematicPlant(c.spec.controller.dt),
    )  # fmt: skip
    human, points = result.human, tuple(c.frame_id for c in cell.control_points)
    h_idx = [human.names.index(g.id) for g in cell.regions]
    for name, run_log in (("ssm", log), ("zcbf_gamma15", zcbf.runs[0].log)):
        new = approach_components(cell, run_log, human)
        old = _approach_by_step(cell, run_log, human, points, h_idx, logged=False)
        out[f"approach_components.{name}"] = _pair(
            lambda run_log=run_log: approach_components(cell, run_log, human),
            lambda run_log=run_log: _approach_by_step(
                cell, run_log, human, points, h_idx, logged=False
            ),
            1,
        ) | {
            "steps": int(run_log.steps),
            "identical": all(a.tobytes() == b.tobytes() for a, b in zip(new, old, strict=True)),
        }
    table = np.round(
        np.hstack([log.t[:, None], log.q, log.qdot, log.x_task, log.x_ref, log.x_nominal, log.d]),
        9,
    )
    out["csv_rows"] = _pair(lambda: csv_rows(table), lambda: _writer_rows(table), 1) | {
        "shape": list(table.shape),
        "identical": csv_rows(table) == _writer_rows(table),
    }
    return out


if __name__ == "__main__":
    main()
