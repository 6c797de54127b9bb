"""The whole compiled filter step in one numba call: the kernels of ``fastkernels`` and DAQP.

``step_kernel`` runs, in one call from Python, what ``fastpath.FastFilter`` otherwise runs
as three kernel calls and ``daqp.solve`` between them: ``pairs_kernel`` (boxes, bounds,
safe sets, covering slots, the task QP), then either the nominal QP (no pair within d_max)
or ``rows_kernel`` (barrier, rows, classification), the QP through DAQP's C entry point
(``daqp_native.native_solve``: ``daqp.solve``'s numbers bit for bit), and ``finish_kernel``
(status, box clip, one-step guard). The same functions on the same numbers in the same
order: the step's results are those of the three-call path bit for bit. What is saved is
the Python between them: the argument unboxing of three kernels (~60 arguments), the
temporaries, and the Python around DAQP.

State is packed so that a call unboxes few arrays: ``F`` (float64) and ``I`` (int64) hold
the filter's constant and work arrays at the offsets of ``Layout`` (which the Python side
views under the names ``fastpath`` uses); each step gets fresh ``rec`` (24, P) float64, ``fl``
(4, P) bool and ``x`` (n,) float64 for the arrays its ``FilterResult`` keeps.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from isocert.safety import daqp_native as dn
from isocert.safety import fastkernels as fk

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

dn.load()  # the solver's symbol, before any kernel below is compiled or loaded

#: step_kernel's outcome (the first element of its tuple).
NOMINAL, ROWS, BAD, MISSING, BRAKE = 0, 1, 2, 3, 4
#: Rows of ``rec``: geo (10), ss (10), out (3: h, u . a_h, centripetal), zeros (the slack).
REC_ROWS, REC_SS, REC_OUT, REC_ZERO = 24, 10, 20, 23

#: Offsets into the header of I (I[0] = n, I[1] = P, then these).
_F_NAMES = (
    "lim", "radius", "v_pfl", "cfg", "rcfg", "gcfg", "box", "uJ", "H", "f", "upper",
    "lower", "C", "phi", "row_lower", "target",
)  # fmt: skip
_I_NAMES = ("ci", "ri", "slot", "key", "prob", "res", "settings", "sense")
HEADER = 2 + len(_F_NAMES) + len(_I_NAMES)


class Layout(NamedTuple):
    """Sizes of the packed arrays and the header of I (offsets of every field)."""

    f_size: int
    i_size: int
    header: IntArray


def layout(n: int, P: int) -> Layout:
    """Where each array lives in F and I for n joints and P pairs (shapes in
    ``fastpath.FastFilter``); the sense buffer is int32 (n + P) in I's words."""
    f_sizes = (4 * n, P, P, 9, 6, 4 + P, 2 * n, P * n, n * n, n, n + P, n + P, P * n, P * n, P, 3)
    i_sizes = (P, P, P, 5 * P, dn.PROB_WORDS, dn.RES_WORDS, dn.SETTINGS_WORDS, (n + P + 1) // 2)
    header = np.zeros(HEADER, dtype=np.int64)
    header[0], header[1] = n, P
    at = 0
    for i, size in enumerate(f_sizes):
        header[2 + i] = at
        at += size
    f_size = at
    at = HEADER
    for i, size in enumerate(i_sizes):
        header[2 + len(f_sizes) + i] = at
        at += size
    return Layout(f_size, at, header)


def f_offset(name: str) -> int:
    return 2 + _F_NAMES.index(name)


def i_offset(name: str) -> int:
    return 2 + len(_F_NAMES) + _I_NAMES.index(name)


@fk._jit
def step_kernel(
    pos: FloatArray,
    vel: FloatArray,
    jac: FloatArray,
    drift: FloatArray,
    q: FloatArray,
    qdot: FloatArray,
    xdd: FloatArray,
    hx: FloatArray,
    hv: FloatArray,
    ha: FloatArray,
    task: int,
    previous_infeasible: bool,
    enabled: bool,
    F: FloatArray,
    I: IntArray,  # noqa: E741
    codes: IntArray,
    store: FloatArray,
    extent: FloatArray,
    dual: FloatArray,
    dual_len: IntArray,
    rec: FloatArray,
    fl: NDArray[np.bool_],
    x: FloatArray,
) -> tuple[int, int, int, int, int, bool, bool]:
    """One filter step (``FastFilter.step``'s three-call path fused, DAQP native).

    Inputs: the control points' kinematics (pos, vel, drift (k, 3), jac (k, 3, n)); q,
    qdot (n,); xdd (3,) the task point's nominal acceleration; hx, hv, ha (R, 3) the
    person; ``task`` the task point; the filter's previous-infeasible flag and its
    ``enabled`` setting; F, I packed (``layout``); the covering store (codes, store,
    extent); the back end's warm start (dual, dual_len). Outputs: rec (24, P) geo, ss,
    out and a row of zeros; fl (4, P); x (n,) qddot [rad/s^2]; F's box, uJ, phi, row_lower.

    Returns (outcome, a, b, k, worst, outside_covering, a_max_clipped), worst the enforced
    pair of the smallest h (``rows_kernel``; 0 where the rows did not run):
    NOMINAL: a = status (0 optimal, 1 infeasible, 2 failed; x is then the clipped 0);
    ROWS: a = status of the hard QP, b = the pair predicted to leave S or -1, k rows;
    BAD: a = the pair whose safe set make_safe_set refuses; MISSING: a covering not in
    the store; BRAKE: a = the pair, b = index into ``fastkernels.REASONS``.
    """
    n, P = I[0], I[1]
    h = I
    lim = F[h[2] : h[2] + 4 * n].reshape((4, n))
    radius = F[h[3] : h[3] + P]
    v_pfl = F[h[4] : h[4] + P]
    cfg = F[h[5] : h[5] + 9]
    rcfg = F[h[6] : h[6] + 6]
    gcfg = F[h[7] : h[7] + 4 + P]
    box = F[h[8] : h[8] + 2 * n].reshape((2, n))
    uJ = F[h[9] : h[9] + P * n].reshape((P, n))
    qp_H = F[h[10] : h[10] + n * n].reshape((n, n))
    qp_f = F[h[11] : h[11] + n]
    upper = F[h[12] : h[12] + n + P]
    lower = F[h[13] : h[13] + n + P]
    qp_C = F[h[14] : h[14] + P * n].reshape((P, n))
    phi = F[h[15] : h[15] + P * n].reshape((P, n))
    row_lower = F[h[16] : h[16] + P]
    target = F[h[17] : h[17] + 3]
    o = 2 + 16
    ci = I[h[o] : h[o] + P]
    ri = I[h[o + 1] : h[o + 1] + P]
    slot = I[h[o + 2] : h[o + 2] + P]
    key = I[h[o + 3] : h[o + 3] + 5 * P].reshape((P, 5))
    prob = I[h[o + 4] : h[o + 4] + dn.PROB_WORDS]
    res = I[h[o + 5] : h[o + 5] + dn.RES_WORDS]
    settings = I[h[o + 6] : h[o + 6] + dn.SETTINGS_WORDS]
    s0 = 2 * h[o + 7]
    sense = I.view(np.int32)[s0 : s0 + n + P]
    geo = rec[0:REC_SS]
    ss = rec[REC_SS:REC_OUT]
    out = rec[REC_OUT:REC_ZERO]
    for p in range(P):
        rec[REC_ZERO, p] = 0.0
        out[0, p] = 0.0
    jtask = jac[task]
    for r3 in range(3):
        target[r3] = xdd[r3] - drift[task, r3]
    within, bad, clipped, missing = fk.pairs_kernel(
        pos, vel, jac, drift, q, qdot, lim, ci, ri, hx, hv, radius, v_pfl, cfg, codes,
        fk.GRID_DOWN, fk.GRID_UP, jtask, target, box, geo, uJ, ss, fl, slot, key, qp_H, qp_f,
        upper, lower,
    )  # fmt: skip
    if bad >= 0:
        return BAD, bad, -1, 0, 0, False, clipped
    if not enabled or not (previous_infeasible or within > 0):
        flag = dn.native_solve(
            prob, res, settings, qp_H, qp_f, qp_C, upper, lower, sense, x, dual, dual_len, 0
        )
        status, _ = fk.finish_kernel(x, flag, box, geo, uJ, ss, fl, out, gcfg)
        if status != 0:
            for j in range(n):
                x[j] = 0.0
            fk.finish_kernel(x, fk.OPTIMAL, box, geo, uJ, ss, fl, out, gcfg)
        return NOMINAL, status, -1, 0, 0, False, clipped
    if missing:
        return MISSING, -1, -1, 0, 0, False, clipped
    brake, reason, k, outside, worst = fk.rows_kernel(
        geo, uJ, ss, slot, store, extent, ri, ha, rcfg, previous_infeasible, fl, out, qp_C,
        upper, lower, row_lower, phi,
    )  # fmt: skip
    if brake >= 0:
        return BRAKE, brake, reason, k, worst, outside, clipped
    flag = dn.native_solve(
        prob, res, settings, qp_H, qp_f, qp_C, upper, lower, sense, x, dual, dual_len, k
    )
    status, exit_pair = fk.finish_kernel(x, flag, box, geo, uJ, ss, fl, out, gcfg)
    return ROWS, status, exit_pair, k, worst, outside, clipped
