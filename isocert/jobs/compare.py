"""``isocert compare``: every scenario cell with every method, side by side.

``compare`` runs each cell with each method of ``isocert.methods.METHODS`` (or the ones asked
for), the ZCBF once per gamma, and returns a :class:`Comparison`: per scenario and run the
cycle time, the worst contact energy ratio E/E_max, whether the task completed, a verdict and
the method's sentence on its outcome. Every method of one cell runs against the same human
motion (same seed) over the same horizon (``isocert.jobs.simulate.horizon_s`` over every method).

Per-run verdict (``RunVerdict``): ``PASS`` if every contact is within E_max and none is
sustained (and, for the ZCBF, no active step left the safe set S, the task completed and the
person came near: the checks of ``isocert.evidence.verdict``); ``FAIL`` if a check failed;
``INCOMPLETE`` if a check could not be made (fail closed); ``NOT APPLICABLE`` when the method
cannot run on the cell (a speed cap at v_PFL = 0), with the reason as its sentence.

Runs go to a local process pool (spawned workers, one job per cell and method), or run in this
process with ``workers=1``. Nothing here prints or writes; ``write_comparison`` writes
comparison.json, comparison.html (and .pdf), comparison.md and junit.xml.
"""

from __future__ import annotations

import math
import multiprocessing
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from isocert.errors import CellError, ModelError
from isocert.evidence.verdict import energy_ratio, run_checks
from isocert.jobs.simulate import RunResult, simulate_cell
from isocert.methods import METHODS, NotApplicableError, make_method, takes_gamma
from isocert.model.build import Cell, load_cell
from isocert.sim.plan import RunPlan

COMPARISON_VERSION = 1
RunVerdict = Literal["PASS", "FAIL", "INCOMPLETE", "NOT APPLICABLE"]
#: The check families a baseline is judged on (S is the ZCBF's own construct).
BASELINE_FAMILIES = ("contact energy", "sustained contact")


@dataclass(frozen=True)
class ComparedRun:
    """One method (at one gamma) on one scenario. SI units; None where not applicable."""

    method: str
    name: str
    gamma: float | None
    cycle_time_s: float | None
    worst_energy_ratio: float | None  # None: not run, or contact where E_max = 0 (see outcome)
    completed: bool
    verdict: RunVerdict
    outcome: str
    contacts: int = 0
    sustained_contacts: int = 0
    min_distance_m: float | None = None
    contact_where_forbidden: bool = False

    def to_json(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "name": self.name,
            "gamma": self.gamma,
            "cycle_time_s": self.cycle_time_s,
            "worst_energy_ratio": self.worst_energy_ratio,
            "completed": self.completed,
            "verdict": self.verdict,
            "outcome": self.outcome,
            "contacts": self.contacts,
            "sustained_contacts": self.sustained_contacts,
            "min_distance_m": self.min_distance_m,
            "contact_where_forbidden": self.contact_where_forbidden,
        }


@dataclass(frozen=True)
class ScenarioResult:
    cell: str  # the cell file as given
    name: str
    description: str
    horizon_s: float
    runs: tuple[ComparedRun, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "cell": self.cell,
            "name": self.name,
            "description": self.description,
            "horizon_s": self.horizon_s,
            "runs": [r.to_json() for r in self.runs],
        }


@dataclass(frozen=True)
class Comparison:
    scenarios: tuple[ScenarioResult, ...]
    methods: tuple[str, ...]
    gammas: tuple[float, ...] | None
    mode: str  # "pybullet" or "kinematic"
    seed: int | None

    @property
    def incomplete(self) -> bool:
        """True if a ZCBF run could not be judged (its task or exposure check not made), or
        there is no ZCBF run at all: baselines alone judge nothing."""
        zcbf = [r for s in self.scenarios for r in s.runs if takes_gamma(r.method)]
        return not zcbf or any(r.verdict == "INCOMPLETE" for r in zcbf)

    @property
    def failed(self) -> bool:
        """True if a ZCBF run (the method that decides a verdict) failed."""
        return any(
            r.verdict == "FAIL" and takes_gamma(r.method) for s in self.scenarios for r in s.runs
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "comparison_version": COMPARISON_VERSION,
            "methods": list(self.methods),
            "gammas": None if self.gammas is None else list(self.gammas),
            "mode": self.mode,
            "seed": self.seed,
            "verdict_rule": (
                "PASS: every contact within E_max and none sustained (ZCBF also: no active "
                "step outside S); FAIL otherwise; completion reported beside"
            ),
            "scenarios": [s.to_json() for s in self.scenarios],
        }


@dataclass(frozen=True)
class _Job:
    cell: str
    method: str
    gammas: tuple[float, ...] | None
    horizon_s: float
    kinematic: bool
    solver: str
    seed: int | None


def compare(
    cells: Sequence[Path | str],
    *,
    methods: Sequence[str] | None = None,
    gammas: Sequence[float] | None = None,
    workers: int = 1,
    kinematic: bool = False,
    solver: str = "daqp",
    seed: int | None = None,
    duration_s: float | None = None,
) -> Comparison:
    """Run every cell with every method; see the module docstring.

    Args:
        cells: cell files (paths relative to the working directory).
        methods: names of ``isocert.methods.METHODS``; default all of them (not the cells'
            ``sim.methods``: a comparison runs every method everywhere it can run).
        gammas: ZCBF gains, 1/s; default each cell's ``safety.gamma``.
        workers: processes (1: in this process).
        kinematic: the pure kinematic loop instead of PyBullet (no geometric contacts).
        duration_s: horizon of every run, s; default per cell, ``horizon_s`` over every
            method that can run on it.

    Raises:
        CellError: a cell file is invalid, or an unknown method name.
    """
    names = tuple(methods or METHODS)
    unknown = [m for m in names if m not in METHODS]
    if unknown:
        raise CellError("--method", "", f"one of {list(METHODS)}; unknown {unknown}")
    if workers < 1:
        raise CellError("--workers", "", f"at least 1 worker, got {workers}")
    loaded = [(str(c), load_cell(c)) for c in cells]
    jobs: list[_Job] = []
    skipped: dict[tuple[str, str], str] = {}
    horizons: dict[str, float] = {}
    for path, cell in loaded:
        runnable = []
        for name in names:
            try:
                runnable.append(make_method(name, cell))
            except NotApplicableError as exc:
                skipped[(path, name)] = str(exc)
        horizons[path] = duration_s or _horizon(cell, runnable)
        g = None if gammas is None else tuple(float(x) for x in gammas)
        jobs += [_Job(path, m.name, g, horizons[path], kinematic, solver, seed) for m in runnable]
    done = _execute(jobs, workers)
    scenarios = []
    for path, cell in loaded:
        runs: list[ComparedRun] = []
        for name in names:
            if (path, name) in skipped:
                runs.append(_not_applicable(name, skipped[(path, name)]))
            else:
                runs += done[(path, name)]
        scenarios.append(
            ScenarioResult(path, cell.spec.name, cell.spec.description, horizons[path], tuple(runs))
        )
    return Comparison(
        tuple(scenarios),
        names,
        None if gammas is None else tuple(float(x) for x in gammas),
        "kinematic" if kinematic else "pybullet",
        seed,
    )


def _horizon(cell: Cell, methods: Sequence[Any]) -> float:
    return RunPlan.from_cell(cell).horizon_s(methods)


def _not_applicable(method: str, reason: str) -> ComparedRun:
    return ComparedRun(
        method, method, None, None, None, False, "NOT APPLICABLE", f"Not applicable: {reason}."
    )


def _execute(jobs: list[_Job], workers: int) -> dict[tuple[str, str], list[ComparedRun]]:
    if workers == 1 or len(jobs) <= 1:
        outs = [run_job(j) for j in jobs]
    else:
        context = multiprocessing.get_context("spawn")  # the caller may hold threads
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            outs = list(pool.map(run_job, jobs))
    return {(j.cell, j.method): out for j, out in zip(jobs, outs, strict=True)}


def run_job(job: _Job) -> list[ComparedRun]:
    """One cell, one method (every gamma for the ZCBF); runs in a worker process."""
    from isocert.sim.runtime import tune_malloc

    tune_malloc()
    cell = load_cell(job.cell)
    plan = RunPlan.from_cell(cell)
    plant = (lambda c: plan.kinematic_plant()) if job.kinematic else None
    try:
        result = simulate_cell(
            cell,
            plan=plan,
            methods=[job.method],
            gammas=job.gammas,
            duration_s=job.horizon_s,
            plant_factory=plant,
            solver=job.solver,
            seed=job.seed,
        )
    except ModelError as exc:  # a model failure in one run must not lose the others
        raise CellError(job.cell, "", f"{job.method}: {exc}") from None
    filter_kind = cell.spec.safety.filter
    return [_compared(r, filter_kind) for r in result.runs]


def _compared(r: RunResult, filter_kind: str) -> ComparedRun:
    data = r.to_json()
    ratios = [energy_ratio(g.worst_contact_energy_J, g.e_max_J) for g in r.regions]
    worst = max(ratios, default=0.0)
    checks = run_checks({"settings": {"safety": {"filter": filter_kind}}, "runs": [data]})
    families = None if takes_gamma(r.method) else BASELINE_FAMILIES
    mine = [
        c
        for c in checks
        if (c.name == r.name or c.name.startswith(f"{r.name}/"))
        and (families is None or c.family in families)
    ]
    made = [c for c in mine if c.checked]
    verdict: RunVerdict
    if made and not all(c.passed for c in made):
        verdict = "FAIL"
    elif not made or len(made) < len(mine):  # a check that could not be made is no pass
        verdict = "INCOMPLETE"
    else:
        verdict = "PASS"
    return ComparedRun(
        method=r.method,
        name=r.name,
        gamma=r.gamma,
        cycle_time_s=r.cycle_time_s,
        worst_energy_ratio=worst if math.isfinite(worst) else None,
        completed=r.completed,
        verdict=verdict,
        outcome=r.outcome,
        contacts=len(r.contacts),
        sustained_contacts=int(data["sustained_contacts"]),
        min_distance_m=r.min_distance_m,
        contact_where_forbidden=not math.isfinite(worst),
    )


def best_zcbf(scenario: ScenarioResult) -> ComparedRun | None:
    """The fastest completed ZCBF run within E_max (the 'best gamma'), if any."""
    ok = [r for r in scenario.runs if takes_gamma(r.method) and r.completed and r.verdict == "PASS"]
    return min(ok, key=lambda r: r.cycle_time_s or math.inf, default=None)
