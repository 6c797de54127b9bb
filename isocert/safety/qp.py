"""The filter's quadratic program, described once, solved by interchangeable back ends.

Problem (docs/method.md section 6, eq. 30), variables x = qddot (n,) [rad/s^2]:

    minimise   |A x - t|^2 + lam |x|^2          A = J (3, n), t = xdd_des - Jdot qdot (3,)
    subject to C x >= lower                      one ZCBF row per pair (m,); -inf = inactive
               lb <= x <= ub                     merged acceleration/velocity/position boxes

Back ends:

- ``daqp`` (default): DAQP, a dual active-set solver for small dense QPs, warm-started with
  the previous step's active set through its multipliers.
- ``cvxpy``: a parametrised (DPP) cvxpy problem compiled once and solved with Clarabel; the
  reference the fast back end is tested against.

Both return a :class:`QpSolution`; neither raises on an infeasible problem. ``relaxed``
problems add one slack per row, s >= 0, C x + s >= lower, with an exact L1 penalty, so they
are always feasible when lb <= ub.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError

FloatArray = NDArray[np.float64]

#: Weight of the L1 slack penalty of a relaxed problem (per unit of row violation).
SLACK_PENALTY = 1e6
#: Rows with lower bounds below this are inactive (kept so the problem size is fixed).
INACTIVE = -1e20
#: Constraint residual tolerated when accepting a solution.
FEASIBILITY_TOL = 1e-6

Status = Literal["optimal", "infeasible", "failed"]
BACKENDS = ("daqp", "daqp-cold", "cvxpy")


@dataclass(frozen=True, slots=True)
class QpProblem:
    """One instance of the filter QP (shapes in brackets, SI units)."""

    A: FloatArray  # (3, n)
    t: FloatArray  # (3,)
    lam: float
    C: FloatArray  # (m, n)
    lower: FloatArray  # (m,)
    lb: FloatArray  # (n,)
    ub: FloatArray  # (n,)

    def hessian(self) -> tuple[FloatArray, FloatArray]:
        """(H, f) of 0.5 x^T H x + f^T x equal to the objective up to a constant."""
        n = self.A.shape[1]
        H = 2.0 * (self.A.T @ self.A + self.lam * np.eye(n))
        f = -2.0 * (self.A.T @ self.t)
        return H, f

    def max_violation(self, x: FloatArray) -> float:
        """Largest violation of the box or the rows at x (0 when feasible)."""
        box = max(float(np.max(self.lb - x, initial=0.0)), float(np.max(x - self.ub, initial=0.0)))
        active = self.lower > INACTIVE
        rows = float(np.max(self.lower[active] - self.C[active] @ x, initial=0.0))
        return max(box, rows)


@dataclass(frozen=True, slots=True)
class QpSolution:
    """A back end's answer. ``x`` is finite whenever ``status == "optimal"``.

    Attributes:
        x: qddot [rad/s^2] (n,).
        slack: row slacks of a relaxed solve (m,), zeros for a hard solve.
        status: "optimal", "infeasible" or "failed" (numerical trouble).
        iterations: the solver's iteration count.
    """

    x: FloatArray
    slack: FloatArray
    status: Status
    iterations: int


class QpBackend(Protocol):
    name: str

    def solve(self, problem: QpProblem, *, relaxed: bool = False) -> QpSolution: ...


class DaqpBackend:
    """DAQP back end. ``warm_start`` passes the previous step's multipliers as the initial
    active set (benchmarks/filter_step.py measures whether it pays on these tiny problems);
    none after a solve that failed (exit flag < 1) or a relaxed one. The multipliers live in
    ``dual[:dual_len[0]]``, which the compiled step (``faststep``) reads and writes too."""

    name = "daqp"

    def __init__(self, *, warm_start: bool = True) -> None:
        import daqp

        self._solve = daqp.solve
        self._warm = warm_start
        # The warm start, shared with the compiled step (``daqp_native.native_solve``): the
        # last solve's multipliers dual[:dual_len[0]], or none when dual_len[0] == -1.
        self.dual = np.zeros(16)
        self.dual_len = np.full(1, -1, dtype=np.int64)
        self._regulariser: tuple[int, float, FloatArray] | None = None
        self._sense: dict[int, NDArray[np.int32]] = {}

    def _hessian(self, p: QpProblem) -> tuple[FloatArray, FloatArray]:
        n = p.A.shape[1]
        if self._regulariser is None or self._regulariser[:2] != (n, p.lam):
            self._regulariser = (n, p.lam, 2.0 * p.lam * np.eye(n))
        At = p.A.T
        H = At @ p.A
        H *= 2.0
        H += self._regulariser[2]
        return H, -2.0 * (At @ p.t)

    def solve(self, problem: QpProblem, *, relaxed: bool = False) -> QpSolution:
        p = problem
        n, m = p.A.shape[1], p.C.shape[0]
        H, f = self._hessian(p)
        if relaxed:
            return self._solve_relaxed(p, H, f)
        active = p.lower > INACTIVE
        k = int(active.sum())
        C = p.C[active] if k < m else p.C
        upper = np.empty(n + k)
        upper[:n], upper[n:] = p.ub, 1e30
        lower = np.empty(n + k)
        lower[:n], lower[n:] = p.lb, p.lower[active]
        return self.solve_prepared(H, f, C, upper, lower, m)

    def solve_prepared(
        self,
        H: FloatArray,
        f: FloatArray,
        C: FloatArray,
        upper: FloatArray,
        lower: FloatArray,
        m: int,
    ) -> QpSolution:
        """The hard problem in DAQP's form: minimise 0.5 x^T H x + f^T x (H (n, n), f (n,))
        with lower[:n] <= x <= upper[:n] and lower[n:] <= C x <= upper[n:] for the k active
        rows C (k, n); ``m`` is the row count of the full problem (the size of the slack).
        ``solve`` and the compiled hot path (``isocert.safety.fastpath``) both end here, so they
        share the warm start."""
        x, exitflag, iterations = self.solve_raw(H, f, C, upper, lower)
        if exitflag == -1:
            status: Status = "infeasible"
        elif exitflag < 1 or not np.isfinite(x).all():
            status = "failed"
        else:
            status = "optimal"
        return QpSolution(x, np.zeros(m), status, iterations)

    def solve_raw(
        self, H: FloatArray, f: FloatArray, C: FloatArray, upper: FloatArray, lower: FloatArray
    ) -> tuple[FloatArray, int, int]:
        """DAQP itself, warm-started: (x (n,), DAQP's exit flag, iterations). The caller
        maps the flag (-1 infeasible, < 1 failed) and checks that x is finite."""
        n, k = H.shape[0], C.shape[0]
        sense = self._sense.get(n + k)
        if sense is None:  # DAQP may write the active set into it: one per size, reused
            sense = self._sense[n + k] = np.zeros(n + k, dtype=np.int32)
        sense[:] = 0
        L = n + k
        dual = self.dual[:L] if self._warm and self.dual_len[0] == L else None
        if not C.flags.c_contiguous:
            C = np.ascontiguousarray(C)
        x, _, exitflag, info = self._solve(H, f, C, upper, lower, sense, dual_start=dual)
        if self._warm and exitflag >= 1:  # no warm start from a failed solve's multipliers
            self.reserve(L)
            self.dual[:L] = info["lam"]
            self.dual_len[0] = L
        else:
            self.dual_len[0] = -1
        return np.asarray(x, dtype=float), int(exitflag), int(info["iterations"])

    def reserve(self, size: int) -> None:
        """Room for the multipliers of a problem with ``size`` bounds and rows (the compiled
        step writes them in place)."""
        if self.dual.shape[0] < size:
            grown = np.zeros(max(size, 2 * self.dual.shape[0]))
            grown[: self.dual.shape[0]] = self.dual
            self.dual = grown

    def _solve_relaxed(self, p: QpProblem, H: FloatArray, f: FloatArray) -> QpSolution:
        n, m = p.A.shape[1], p.C.shape[0]
        # Variables [x, s]; a small quadratic weight on s keeps the Hessian positive definite.
        Hs = np.zeros((n + m, n + m))
        Hs[:n, :n] = H
        Hs[n:, n:] = np.eye(m) * 1e-6
        fs = np.concatenate([f, np.full(m, SLACK_PENALTY)])
        active = p.lower > INACTIVE
        lower_rows = np.where(active, p.lower, INACTIVE)
        C = np.hstack([p.C, np.eye(m)])
        upper = np.concatenate([p.ub, np.full(m, 1e30), np.full(m, 1e30)])
        lower = np.concatenate([p.lb, np.zeros(m), lower_rows])
        sense = np.zeros(n + 2 * m, dtype=np.int32)
        # Simple bounds: x in box, s >= 0; then the rows C x + s >= lower.
        x, _, exitflag, info = self._solve(Hs, fs, C, upper, lower, sense)
        x = np.asarray(x, dtype=float)
        self.dual_len[0] = -1
        ok = exitflag >= 1 and np.all(np.isfinite(x))
        return QpSolution(
            x[:n] if ok else np.zeros(n),
            np.maximum(x[n:], 0.0) if ok else np.zeros(m),
            "optimal" if ok else "failed",
            int(info["iterations"]),
        )


class CvxpyBackend:
    """cvxpy + Clarabel back end: one DPP problem per (n, m), compiled on first use."""

    name = "cvxpy"

    def __init__(self) -> None:
        import cvxpy

        self._cp = cvxpy
        self._problems: dict[tuple[int, int, bool], tuple[Any, dict[str, Any]]] = {}

    def _problem(self, n: int, m: int, relaxed: bool) -> tuple[Any, dict[str, Any]]:
        key = (n, m, relaxed)
        if key not in self._problems:
            cp = self._cp
            x = cp.Variable(n)
            par = {
                "A": cp.Parameter((3, n)),
                "t": cp.Parameter(3),
                "sqrt_lam": cp.Parameter(nonneg=True),
                "C": cp.Parameter((m, n)),
                "lower": cp.Parameter(m),
                "lb": cp.Parameter(n),
                "ub": cp.Parameter(n),
            }
            cost = cp.sum_squares(par["A"] @ x - par["t"]) + cp.sum_squares(par["sqrt_lam"] * x)
            cons = [x >= par["lb"], x <= par["ub"]]
            s = cp.Variable(m) if relaxed else None
            if s is not None:
                cost = cost + SLACK_PENALTY * cp.sum(s) + 1e-6 * 0.5 * cp.sum_squares(s)
                cons += [s >= 0, par["C"] @ x + s >= par["lower"]]
            elif m:
                cons.append(par["C"] @ x >= par["lower"])
            prob = cp.Problem(cp.Minimize(cost), cons)
            if not prob.is_dcp(dpp=True):
                raise ModelError("internal: the filter QP is not DPP")
            par["x"], par["s"] = x, s
            self._problems[key] = (prob, par)
        return self._problems[key]

    def solve(self, problem: QpProblem, *, relaxed: bool = False) -> QpSolution:
        p = problem
        n, m = p.A.shape[1], p.C.shape[0]
        active = p.lower > INACTIVE
        # cvxpy parameters must be finite: an inactive row becomes a trivially loose one.
        loose = -1e9 * (1.0 + np.abs(p.C).sum(axis=1))
        prob, par = self._problem(n, m, relaxed)
        par["A"].value, par["t"].value = p.A, p.t
        par["sqrt_lam"].value = float(np.sqrt(p.lam))
        par["C"].value = p.C
        par["lower"].value = np.where(active, p.lower, loose)
        par["lb"].value, par["ub"].value = p.lb, p.ub
        try:
            prob.solve(solver=self._cp.CLARABEL)
        except self._cp.error.SolverError:
            return QpSolution(np.zeros(n), np.zeros(m), "failed", 0)
        x = par["x"].value
        stats = prob.solver_stats
        iterations = int(stats.num_iters or 0) if stats is not None else 0
        if prob.status in ("infeasible", "infeasible_inaccurate"):
            return QpSolution(np.zeros(n), np.zeros(m), "infeasible", iterations)
        if x is None or prob.status not in ("optimal", "optimal_inaccurate"):
            return QpSolution(np.zeros(n), np.zeros(m), "failed", iterations)
        x = np.asarray(x, dtype=float)
        slack = np.maximum(np.asarray(par["s"].value, dtype=float), 0.0) if relaxed else np.zeros(m)
        return QpSolution(x, slack, "optimal", iterations)


def make_backend(name: str) -> QpBackend:
    """A fresh back end by name ("daqp", "daqp-cold" or "cvxpy"); each keeps its own
    warm-start state."""
    if name == "daqp":
        return DaqpBackend()
    if name == "daqp-cold":
        return DaqpBackend(warm_start=False)
    if name == "cvxpy":
        return CvxpyBackend()
    raise ModelError(f"unknown QP solver {name!r}; choose one of: {', '.join(BACKENDS)}")
