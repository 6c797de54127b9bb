"""The compiled hot path of the safety filter: one control step in one numba call.

The kernels are in ``isocert.safety.fastkernels`` (and the fused step in
``isocert.safety.faststep``); this module holds their state and calls them.

``isocert.safety.filter.SafetyFilter`` (hot path "numpy") is the reference; this module computes the
same step (docs/method.md section 6, paper eqs. 7-13, 20-30) with the fewest Python calls:

1. ``pairs_kernel``: the boxes, pair geometry (eqs. 7-9), the bounds v_max, a_max along u_s
   (12, 13), each pair's safe set (``safeset.make_safe_set``, inlined) and the cache key of
   its normalised covering (``covering._key_scales``, inlined, same grid tables), looked up
   in this filter's store of normalised coverings (a sorted array of key codes);
2. ``rows_kernel``: the covering scaled to SI, the barrier h and its weights, the ZCBF rows
   (28, 29), v_up / contact / hazard logic, the fallback pair, and the QP matrices in DAQP's
   form (H, f, active rows, bounds);
3. DAQP (the same solver and warm start as ``qp.DaqpBackend``), then ``finish_kernel``: the
   box clip and the one-step guard.

With the warm-started DAQP back end (the default) the three run in one call,
``faststep.step_kernel``, which calls DAQP's C entry point itself (``daqp_native``: the
numbers of ``daqp.solve`` bit for bit); the constant and work arrays are packed in two arrays
(``F``, ``I``) so that the call unboxes few. Where that call is not available (another
back end, a daqp release whose structs are not known, ``ISOCERT_DAQP_NATIVE=0``) the three
kernels run as separate calls with the back end's own solve (``step_split``): the same
numbers in either case (tests/test_daqp_native.py).

Rare branches (a covering not yet in the store, a relaxed re-solve, a safe set that
``make_safe_set`` would refuse, a non-DAQP back end) call the reference code, so they behave
exactly as the NumPy path. The two paths agree to rounding (tests/test_fastpath.py checks
<= 1e-9 on random states and identical whole runs).

Compiled functions are cached on disk (numba ``cache=True``, in ``__pycache__`` beside this
file or NUMBA_CACHE_DIR): the first run in a fresh environment compiles for a few seconds
(``benchmarks/filter_step.py`` reports it), later runs load in well under a second.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from isocert.safety import covering as _cov
from isocert.safety import daqp_native as dn
from isocert.safety import fastkernels as fk
from isocert.safety import faststep as fs
from isocert.safety.bounds import PairBounds
from isocert.safety.filter import make_result, result_of
from isocert.safety.qp import DaqpBackend, QpProblem
from isocert.safety.stages import StepArrays
from isocert.safety.zcbf import (
    CONTACT_RELEASE_MAX_M_S,
    CONTACT_RELEASE_MIN_M_S,
    CONTACT_RELEASE_S,
    H_SATURATION,
    PairGeometry,
)

if TYPE_CHECKING:
    from isocert.model.robot import PointKinematics
    from isocert.safety.filter import FilterResult, SafetyFilter

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
REASONS = fk.REASONS


class FastFilter:
    """The compiled step of one ``SafetyFilter`` (its settings, pairs and limits), with the
    store of normalised coverings it has met (``codes`` sorted, ``store`` (K, 4, m))."""

    def __init__(self, owner: SafetyFilter) -> None:
        self.owner = owner
        pr, s = owner.pairs, owner.settings
        self.P, self.n = len(pr.radius), int(owner.qdot_max.shape[0])
        n, P = self.n, self.P
        # Constant and work arrays live packed in F (float64) and I (int64) at the offsets of
        # faststep.layout, so that the fused step unboxes two arrays for them; the names
        # below are views.
        lay = fs.layout(n, P)
        self.F = np.zeros(lay.f_size)
        self.I = np.zeros(lay.i_size, dtype=np.int64)
        self.I[: fs.HEADER] = lay.header
        self.lim = self._f("lim", (4, n))
        self.lim[:] = np.stack([owner.qdot_max, owner.qddot_max, owner.q_lower, owner.q_upper])
        self.ci = self._i("ci", (P,))
        self.ci[:] = pr.point_index
        self.ri = self._i("ri", (P,))
        self.ri[:] = pr.region_index
        self.radius = self._f("radius", (P,))  # set_sensing_bound writes it
        self.radius[:] = pr.radius
        self.true_radius = np.ascontiguousarray(pr.true_radius, dtype=np.float64)
        self.v_pfl = self._f("v_pfl", (P,))
        self.v_pfl[:] = pr.v_pfl
        nan = math.nan
        self.cfg = self._f("cfg", (9,))
        self.cfg[:] = [
            s.dt,
            1.0 if s.braking_accel == "velocity_box" else 0.0,
            0.0 if s.braking == "paper" else 1.0,
            s.v_star,
            1.0 if s.kind == "extended" else 0.0,
            s.v_h_max,
            nan if s.v_up is None else s.v_up,
            nan if s.d_max is None else s.d_max,
            s.lam,
        ]
        release = [CONTACT_RELEASE_S, CONTACT_RELEASE_MIN_M_S, CONTACT_RELEASE_MAX_M_S]
        self.rcfg = self._f("rcfg", (6,))
        self.rcfg[:] = [s.gamma, s.dt, *release, H_SATURATION]
        self.gcfg = self._f("gcfg", (4 + P,))
        self.gcfg[:] = np.concatenate(
            [[s.dt, self.cfg[2], s.v_star, 1.0 if s.discrete_guard else 0.0], self.v_pfl]
        )
        self.m = owner.cache.n
        self.codes = np.zeros(0, dtype=np.int64)
        self.store = np.zeros((0, 4, self.m))
        self.extent = np.zeros((0, 3))
        self.slot = self._i("slot", (P,))
        self.key = self._i("key", (P, 5))
        self.box = self._f("box", (2, n))
        self.uJ = self._f("uJ", (P, n))
        self.H = self._f("H", (n, n))
        self.f = self._f("f", (n,))
        self.upper = self._f("upper", (n + P,))
        self.lower = self._f("lower", (n + P,))
        self.C = self._f("C", (P, n))
        self.phi = self._f("phi", (P, n))
        self.row_lower = self._f("row_lower", (P,))
        # DAQP's C entry point from the fused step, where this daqp release allows it
        self.native = dn.load()
        if self.native is not None:
            self._i("settings", (dn.SETTINGS_WORDS,))[:] = self.native

    def _f(self, name: str, shape: tuple[int, ...]) -> FloatArray:
        at = int(self.I[fs.f_offset(name)])
        return self.F[at : at + math.prod(shape)].reshape(shape)

    def _i(self, name: str, shape: tuple[int, ...]) -> IntArray:
        at = int(self.I[fs.i_offset(name)])
        return self.I[at : at + math.prod(shape)].reshape(shape)

    # -- store -------------------------------------------------------------------------

    def _fill(self, p: int, ss: FloatArray) -> None:
        """Put pair p's normalised covering into the store (from the shared cache, built on a
        miss), checking that the compiled key equals ``covering.params_key``."""
        f = self.owner
        params = f.safe_set(p, float(ss[1, p]), float(ss[2, p]))
        key = _cov.params_key(params, self.m)
        nc = f.cache.normalised(params)
        if key[2:] != tuple(int(x) for x in self.key[p]):
            raise RuntimeError(  # an internal invariant, never bad input
                f"fast path: compiled covering key {self.key[p].tolist()} != {key}"
            )
        code = fk.key_code(*key[2:])
        i = int(np.searchsorted(self.codes, code))
        if i < len(self.codes) and self.codes[i] == code:
            return
        entry = np.stack([nc.D, nc.a, nc.V, nc.b])[None]
        ext = np.array([[(nc.D + nc.a).max(), (nc.V - nc.b).min(), (nc.V + nc.b).max()]])
        self.codes = np.insert(self.codes, i, code)
        self.store = np.concatenate([self.store[:i], entry, self.store[i:]])
        self.extent = np.concatenate([self.extent[:i], ext, self.extent[i:]])

    def _resolve_slots(self, ss: FloatArray) -> bool:
        """Fill the store for every pair without a slot; False if a key is beyond the
        compiled grid (the caller then takes the reference step)."""
        if np.any(self.slot == -2):
            return False
        for p in np.flatnonzero(self.slot < 0).tolist():
            self._fill(p, ss)
        codes = np.array([fk.key_code(*(int(x) for x in row)) for row in self.key], dtype=np.int64)
        self.slot[:] = np.searchsorted(self.codes, codes)
        return True

    def pair_bounds(
        self,
        kin: PointKinematics,
        qdot: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        true_radius: bool,
    ) -> PairBounds:
        """``SafetyFilter.pair_bounds`` compiled (the loop's logging and checks use it)."""
        P, n = self.P, self.n
        geo = np.empty((10, P))
        ss = np.empty((3, P))
        uJ = np.empty((P, n))
        fk.bounds_kernel(
            kin.position, kin.velocity, kin.jacobian, kin.drift, qdot, self.lim, self.ci,
            self.ri, human_position, human_velocity,
            self.true_radius if true_radius else self.radius, self.cfg, geo, uJ, ss,
        )  # fmt: skip
        g = PairGeometry(geo[0], geo[1], geo[2], geo[3:6].T, geo[6:9].T, geo[9] != 0.0)
        return PairBounds(g, uJ, ss[0], ss[1], ss[2])

    def boxes(self, q: FloatArray, qdot: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``SafetyFilter.boxes`` compiled (``fk.boxes_kernel``): lb, ub (n,) rad/s^2; other
        shapes or types go to the reference (which raises where NumPy does)."""
        n = self.n
        if not (
            type(q) is np.ndarray and type(qdot) is np.ndarray
            and q.shape == (n,) and qdot.shape == (n,)
            and q.dtype == np.float64 and qdot.dtype == np.float64
        ):  # fmt: skip
            return self.owner.boxes_reference(q, qdot)
        box = np.empty((2, n))
        fk.boxes_kernel(q, qdot, self.lim, self.cfg[0], box)
        return box[0], box[1]

    # -- one step ----------------------------------------------------------------------

    def _solve(self, k: int) -> tuple[FloatArray, int]:
        """DAQP on the prepared problem with k rows: (x, exit flag); a solver exception is
        recorded and becomes a failed solve (flag 0), as in ``SafetyFilter._solve``."""
        n = self.n
        try:
            backend = self.owner.backend
            assert isinstance(backend, DaqpBackend)
            x, flag, _ = backend.solve_raw(
                self.H, self.f, self.C[:k], self.upper[: n + k], self.lower[: n + k]
            )
        except Exception as exc:  # any solver fault must end in braking
            self.owner.solver_errors.append(f"{type(exc).__name__}: {exc}")
            return np.zeros(n), 0
        return x, flag

    def _solve_generic(
        self, J_task: FloatArray, target: FloatArray, box: FloatArray, rows: bool
    ) -> tuple[FloatArray, int]:
        """Another back end (cvxpy, daqp-cold) through ``QpProblem``: (x, exit flag)."""
        f, n = self.owner, self.n
        C = self.phi.copy() if rows else np.zeros((0, n))
        lower = self.row_lower.copy() if rows else np.zeros(0)
        sol = f._solve(QpProblem(J_task, target, f.settings.lam, C, lower, box[0], box[1]))
        flag = {"optimal": fk.OPTIMAL, "infeasible": -1}.get(sol.status, 0)
        return np.array(sol.x, dtype=np.float64), flag

    def step(
        self,
        kin: PointKinematics,
        q: FloatArray,
        qdot: FloatArray,
        task_point: int,
        xdd_des: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        human_acceleration: FloatArray,
    ) -> FilterResult | None:
        """``SafetyFilter.step`` compiled; None where the caller must take the reference
        step (a safe set make_safe_set refuses, which then raises there; a covering key
        beyond the compiled grid). With the warm-started DAQP back end and the native call
        available, one fused kernel (``faststep.step_kernel``); otherwise three kernels and
        the back end's own solve (``step_split``): the same numbers."""
        f = self.owner
        backend = f.backend  # read every step (a caller may swap it)
        if self.native is None or type(backend) is not DaqpBackend or not backend._warm:
            return self.step_split(
                kin, q, qdot, task_point, xdd_des,
                human_position, human_velocity, human_acceleration,
            )  # fmt: skip
        P, n = self.P, self.n
        if backend.dual.shape[0] < n + P:
            backend.reserve(n + P)
        rec = np.empty((fs.REC_ROWS, P))
        fl = np.zeros((4, P), dtype=np.bool_)
        x = np.empty(n)
        while True:
            outcome, a, b, _k, worst, outside, clipped = fs.step_kernel(
                kin.position, kin.velocity, kin.jacobian, kin.drift, q, qdot, xdd_des,
                human_position, human_velocity, human_acceleration, task_point,
                f._previous_infeasible, f.settings.enabled, self.F, self.I, self.codes,
                self.store, self.extent, backend.dual, backend.dual_len, rec, fl, x,
            )  # fmt: skip
            if outcome != fs.MISSING:
                break
            if not self._resolve_slots(rec[fs.REC_SS : fs.REC_OUT]):
                return None
        if outcome == fs.NOMINAL:  # no pair within d_max: h = 0, inside all False
            return result_of(
                x, rec[fs.REC_ZERO], rec[0], rec[1], rec[fs.REC_OUT], rec[fs.REC_SS + 1],
                rec[fs.REC_SS + 2], fl[0], fl[1], False, clipped, -1, "", a != 0, fk.STATUS[a],
            )  # fmt: skip
        if outcome == fs.BAD:
            return None
        common = StepArrays(
            rec[0], rec[1], rec[fs.REC_OUT], rec[fs.REC_SS + 1], rec[fs.REC_SS + 2], fl[0],
            fl[1], outside, clipped,
        )  # fmt: skip
        lb, ub = self.box[0], self.box[1]
        if outcome == fs.BRAKE:
            f._previous_infeasible = False
            return f._brake(a, self.uJ, lb, ub, False, fk.REASONS[b], "skipped", common)
        return self._after_solve(
            kin, task_point, xdd_des, x, a, b, worst, rec[fs.REC_ZERO], common,
            (
                self.box, self.uJ, rec[0 : fs.REC_SS], rec[fs.REC_SS : fs.REC_OUT], fl,
                rec[fs.REC_OUT : fs.REC_ZERO],
            ),
        )  # fmt: skip

    def _after_solve(
        self,
        kin: PointKinematics,
        task_point: int,
        xdd_des: FloatArray,
        x: FloatArray,
        code: int,
        exit_pair: int,
        worst: int,
        zeros: FloatArray,
        common: StepArrays,
        arrays: tuple[FloatArray, FloatArray, FloatArray, FloatArray, BoolArray, FloatArray],
    ) -> FilterResult:
        """After the hard QP with rows (status ``code``, the guard's ``exit_pair``): the
        relaxed re-solve of an infeasible one, the guard's brake, or the result. ``arrays``:
        box, uJ, geo, ss, fl, out of this step."""
        f, s = self.owner, self.owner.settings
        box, uJ, geo, ss, fl, out = arrays
        lb, ub = box[0], box[1]
        status: str = fk.STATUS[code]
        infeasible, slack = code != 0, zeros
        if infeasible:
            J_task = kin.jacobian[task_point]
            target = xdd_des - kin.drift[task_point]
            problem = QpProblem(
                J_task, target, s.lam, self.phi.copy(), self.row_lower.copy(), lb, ub
            )
            relaxed = f._solve(problem, relaxed=True)
            f._previous_infeasible = True
            status = f"{status}/relaxed {relaxed.status}"
            if relaxed.status != "optimal":
                return f._brake(worst, uJ, lb, ub, True, "relaxed QP failed", status, common)
            x, slack = np.array(relaxed.x, dtype=np.float64), relaxed.slack
            _, exit_pair = fk.finish_kernel(x, fk.OPTIMAL, box, geo, uJ, ss, fl, out, self.gcfg)
        if exit_pair >= 0:
            return f._brake(
                exit_pair, uJ, lb, ub, infeasible, "predicted to leave S", status, common
            )
        return make_result(x, slack, common, infeasible=infeasible, status=status)

    def step_split(
        self,
        kin: PointKinematics,
        q: FloatArray,
        qdot: FloatArray,
        task_point: int,
        xdd_des: FloatArray,
        human_position: FloatArray,
        human_velocity: FloatArray,
        human_acceleration: FloatArray,
    ) -> FilterResult | None:
        """``SafetyFilter.step`` compiled; None where the caller must take the reference
        step (a safe set make_safe_set refuses, which then raises there; a covering key
        beyond the compiled grid)."""
        f, P, n = self.owner, self.P, self.n
        s = f.settings
        J_task = kin.jacobian[task_point]
        target = xdd_des - kin.drift[task_point]
        box = np.empty((2, n))
        geo = np.empty((10, P))
        ss = np.empty((10, P))
        fl = np.zeros((4, P), dtype=np.bool_)
        uJ = np.empty((P, n))
        within, bad, clipped, missing = fk.pairs_kernel(
            kin.position, kin.velocity, kin.jacobian, kin.drift, q, qdot, self.lim, self.ci,
            self.ri, human_position, human_velocity, self.radius, self.v_pfl, self.cfg,
            self.codes, fk.GRID_DOWN, fk.GRID_UP, J_task, target, box, geo, uJ, ss, fl, self.slot,
            self.key, self.H, self.f, self.upper, self.lower,
        )  # fmt: skip
        if bad >= 0:
            return None
        zeros = np.zeros(P)
        # The owner's back end, read every step (a caller may swap it).
        backend = f.backend
        fast_qp = isinstance(backend, DaqpBackend) and backend._warm
        if not s.enabled or not (f._previous_infeasible or within):
            x, flag = self._solve(0) if fast_qp else self._solve_generic(J_task, target, box, False)
            nominal, _ = fk.finish_kernel(x, flag, box, geo, uJ, ss, fl, geo, self.gcfg)
            if nominal:
                x = np.zeros(n)
                fk.finish_kernel(x, fk.OPTIMAL, box, geo, uJ, ss, fl, geo, self.gcfg)
            common = StepArrays(
                geo[0], geo[1], zeros, ss[1], ss[2], fl[0], fl[1], False, clipped
            )  # stage "classify" did not run: inside is all False
            return make_result(x, zeros, common, infeasible=nominal != 0, status=fk.STATUS[nominal])
        if missing and not self._resolve_slots(ss):
            return None
        out = np.empty((3, P))
        brake, reason, k, outside, worst = fk.rows_kernel(
            geo, uJ, ss, self.slot, self.store, self.extent, self.ri, human_acceleration,
            self.rcfg,
            f._previous_infeasible, fl, out, self.C, self.upper, self.lower, self.row_lower,
            self.phi,
        )  # fmt: skip
        common = StepArrays(geo[0], geo[1], out[0], ss[1], ss[2], fl[0], fl[1], outside, clipped)
        lb, ub = box[0], box[1]
        if brake >= 0:
            f._previous_infeasible = False
            return f._brake(brake, uJ, lb, ub, False, fk.REASONS[reason], "skipped", common)
        x, flag = self._solve(k) if fast_qp else self._solve_generic(J_task, target, box, True)
        code, exit_pair = fk.finish_kernel(x, flag, box, geo, uJ, ss, fl, out, self.gcfg)
        return self._after_solve(
            kin, task_point, xdd_des, x, code, exit_pair, worst, zeros, common,
            (box, uJ, geo, ss, fl, out),
        )  # fmt: skip
