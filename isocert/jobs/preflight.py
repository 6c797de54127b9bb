"""Everything ``isocert simulate`` needs, checked before anything runs.

``preflight(cell)`` is what ``isocert validate`` runs after loading the cell, and what
``simulate`` runs before its first step: the task frame and the task reference, the planned
methods against the regions (``pfl_conservative`` needs v_PFL > 0 everywhere), the human
motion (synthetic parameters, or the recorded file read with the same loader as a run), and
the step budget. Every problem is a :class:`CellError` naming the file (or the option) and
the key.

Step budget: a run stores every control step in memory (``isocert.sim.loop.RunLog``), so the
horizon is refused before anything is allocated when a run would take more than
``MAX_STEPS_PER_RUN`` steps (horizon / controller.dt), or when the logs of all runs together
would take more than ``MAX_LOG_BYTES`` (estimated from the number of joints, pairs and
regions). Both are documented in the README.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from isocert.errors import CellError, ModelError
from isocert.model.build import Cell

#: Most control steps one run may take (2e6 steps = 4000 s at dt = 2 ms).
MAX_STEPS_PER_RUN = 2_000_000
#: Most memory the logs of all runs of one `simulate` may take (estimated), bytes.
MAX_LOG_BYTES = 8 << 30


@dataclass(frozen=True)
class Preflight:
    """What a `simulate` of the cell would run (all checked).

    Attributes:
        runs: (method, gamma [1/s] or None) in run order.
        horizon_s: horizon of every run, s.
        steps_per_run: control steps of every run.
        log_bytes: estimated memory of all run logs and the human samples, bytes.
        pfl_time_scale: how many times slower pfl_conservative plays the task (>= 1).
        motion: description of the human motion source ("" if not checked).
    """

    runs: tuple[tuple[str, float | None], ...]
    horizon_s: float
    steps_per_run: int
    log_bytes: int
    pfl_time_scale: float
    motion: str


def _where(cell: Cell, duration_s: float | None) -> tuple[str, str]:
    """(file, key) that set the horizon, for the budget error."""
    if duration_s is not None:
        return "--duration", ""
    if cell.spec.sim.duration is not None:
        return str(cell.path), "sim.duration"
    return str(cell.path), "task"


def check_steps(cell: Cell, horizon_s: float, duration_s: float | None, runs: int) -> int:
    """Control steps per run for ``horizon_s``; CellError above the budget (module docs)."""
    file, key = _where(cell, duration_s)
    dt = cell.spec.controller.dt
    steps = horizon_s / dt
    if not (math.isfinite(steps) and steps > 0.0):
        raise CellError(file, key, f"a finite positive horizon in s, got {horizon_s!r}")
    if steps > MAX_STEPS_PER_RUN:
        raise CellError(
            file,
            key,
            f"a run of at most {MAX_STEPS_PER_RUN} control steps; {horizon_s:.6g} s at "
            f"controller.dt = {dt:g} s is {steps:.3g} steps: shorten the horizon "
            f"(sim.duration, --duration, task.cycles or durations) or raise controller.dt",
        )
    count = max(1, round(steps))  # as the runs sample the motion (human.motion.samples)
    total = estimated_log_bytes(cell, count, runs)
    if total > MAX_LOG_BYTES:
        raise CellError(
            file,
            key,
            f"runs whose logs fit in {MAX_LOG_BYTES / 2**30:g} GiB; {runs} run(s) of {count} "
            f"steps with {len(cell.pair_names)} pair(s) need about {total / 2**30:.3g} GiB: "
            f"shorten the horizon, raise controller.dt or run fewer methods/gammas",
        )
    return count


def estimated_log_bytes(cell: Cell, steps: int, runs: int) -> int:
    """Bytes of ``runs`` RunLogs of ``steps`` steps plus the human samples (float64)."""
    n, P, R = cell.robot.n, len(cell.pair_names), len(cell.regions)
    K = len(cell.control_points)  # RunLog.point_position / point_velocity: (T, K, 3) each
    per_run = 8 * (12 + 2 * n + 5 * P + 2 * R + 6 * K) + (P + 5) + 8  # floats, bools, reasons
    human = 8 * R * 3 * 6 + R  # true and estimated position, velocity, acceleration
    return steps * (runs * per_run + human)


def preflight(
    cell: Cell,
    *,
    gammas: Sequence[float] | None = None,
    duration_s: float | None = None,
    seed: int | None = None,
    motion: bool = True,
) -> Preflight:
    """Check what `simulate` checks before it runs (module docstring); ``motion=False``
    skips reading the human motion (the run reads it again)."""
    from isocert.jobs.simulate import planned_runs
    from isocert.sim.plan import run_horizon_s
    from isocert.sim.scenario import build_reference, method_for, motion_source, task_frame_index

    file = str(cell.path)
    frame_ids, task_point = task_frame_index(cell)
    reference = build_reference(cell, frame_ids, task_point)
    dt = cell.spec.controller.dt
    if not reference.duration_s / dt <= MAX_STEPS_PER_RUN:
        raise CellError(
            file,
            "task",
            f"a task cycle of at most {MAX_STEPS_PER_RUN} control steps; it lasts "
            f"{reference.duration_s:.6g} s, {reference.duration_s / dt:.3g} steps at "
            f"controller.dt = {dt:g} s: fewer cycles, shorter durations or a higher speed",
        )
    plan = tuple(planned_runs(cell, gammas))
    # every method must be able to run on this cell (a speed cap at v_PFL = 0 cannot)
    methods = [method_for(cell, name) for name in dict.fromkeys(name for name, _ in plan)]
    try:
        slowest = max((m.planned_duration_s(reference) for m in methods), default=0.0)
    except ModelError as exc:
        raise CellError(file, "sim.methods", str(exc)) from None
    scale = max(slowest / max(reference.duration_s, dt), 1.0)
    horizon = (
        float(duration_s) if duration_s is not None else run_horizon_s(cell, reference, methods)
    )
    steps = check_steps(cell, horizon, duration_s, len(plan))
    description = ""
    if motion:
        source = motion_source(cell, cell.spec.sim.seed if seed is None else seed)
        description = source.description
    return Preflight(
        runs=plan,
        horizon_s=horizon,
        steps_per_run=steps,
        log_bytes=estimated_log_bytes(cell, steps, len(plan)),
        pfl_time_scale=scale,
        motion=description,
    )
