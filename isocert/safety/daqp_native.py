"""DAQP's own C entry point, called from the compiled filter step (no Python in between).

``daqp.solve(H, f, A, bupper, blower, sense, dual_start=lam)`` (the Python package, which
``qp.DaqpBackend`` calls) does this in its Cython layer: copy ``sense``, mark the constraints
whose multiplier in ``lam`` is beyond 1e-12 active (``daqp_dual_init_active``), fill a
``DAQPProblem`` and a ``DAQPResult`` and call ``daqp_quadprog`` with the default
``DAQPSettings``. ``native_solve`` below does the same from numba: the same C function of the
same shared library on the same arrays with the same settings, so x, the exit flag and the
multipliers are those of ``daqp.solve`` bit for bit (``tests/test_daqp_native.py``); what is
saved is the Python around the call (~4 of ~5 us a solve for the filter's 6-variable QP).

The structs are laid out as in DAQP 0.11.0's ``types.h`` / ``api.h`` (x86_64 / aarch64 LP64):
``load()`` enables the native call only for a daqp release in ``ABI_VERSIONS`` whose default
settings read back as expected and whose answers equal ``daqp.solve``'s on a set of test
problems; otherwise (another release, another platform, ``ISOCERT_DAQP_NATIVE=0``) the
compiled step solves through ``daqp.solve`` as before. The kernels call the symbol
``isocert_daqp_quadprog``, registered with LLVM by ``load()`` (before any kernel is compiled
or loaded from the cache): DAQP's function when enabled, a no-op otherwise (never called
then), so that cached kernels always link.

Buffers (int64): ``prob`` (10) a ``DAQPProblem``, ``res`` (8) a ``DAQPResult``, ``settings``
(17) a ``DAQPSettings``; ``sense`` int32 (>= n + rows); ``dual`` float64 (>= n + rows) the
previous solve's multipliers, valid when ``dual_len[0]`` equals this problem's n + rows.
"""

from __future__ import annotations

import ctypes
import os
from importlib import metadata

import llvmlite.binding as llvm
import numba
import numpy as np
from numba import types
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: daqp releases whose C structs are the ones laid out below (checked further at load).
ABI_VERSIONS = ("0.11.0",)
#: Set to 0 to solve through ``daqp.solve`` even where the native call is available.
NATIVE_ENV = "ISOCERT_DAQP_NATIVE"
SYMBOL = "isocert_daqp_quadprog"
PROB_WORDS, RES_WORDS, SETTINGS_WORDS = 10, 8, 17
#: daqp_dual_init_active: multipliers within this of 0 leave a constraint inactive.
DUAL_TOL = 1e-12
_ACTIVE, _LOWER = 1, 2  # DAQP's sense bits (constants.h)

_quadprog = types.ExternalFunction(SYMBOL, types.void(types.intp, types.intp, types.intp))

_NOOP = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p)(
    lambda res, prob, settings: None
)
_STATE: dict[str, object] = {}


@numba.njit(cache=True, nogil=True)
def native_solve(
    prob: IntArray,
    res: IntArray,
    settings: IntArray,
    H: FloatArray,
    f: FloatArray,
    C: FloatArray,
    upper: FloatArray,
    lower: FloatArray,
    sense: NDArray[np.int32],
    x: FloatArray,
    dual: FloatArray,
    dual_len: IntArray,
    k: int,
) -> int:
    """``daqp.solve(H, f, C[:k], upper[:n + k], lower[:n + k], zeros, dual_start=dual)``
    into x (n,), warm-started from ``dual`` when ``dual_len[0] == n + k``: H (n, n), f (n,),
    C (>= k, n) C-contiguous, the first n bounds simple. Returns DAQP's exit flag; afterwards
    ``dual[:n + k]`` holds the multipliers and ``dual_len[0] = n + k`` if the flag is >= 1
    (solved), else ``dual_len[0] = -1`` (no warm start from a failed solve)."""
    n = H.shape[0]
    m = n + k
    pv = prob.view(np.int32)
    pv[0], pv[1], pv[2], pv[3] = n, m, n, 0
    prob[2] = H.ctypes.data
    prob[3] = f.ctypes.data
    prob[4] = C.ctypes.data if k > 0 else 0
    prob[5] = upper.ctypes.data
    prob[6] = lower.ctypes.data
    prob[7] = sense.ctypes.data
    prob[8] = 0  # break_points
    pv[18], pv[19] = 0, 0  # nh, problem_type (QP)
    warm = dual_len[0] == m
    for i in range(m):
        s = 0
        if warm:  # daqp_dual_init_active on a zeroed sense
            if dual[i] > DUAL_TOL:
                s = _ACTIVE
            elif dual[i] < -DUAL_TOL:
                s = _ACTIVE + _LOWER
        sense[i] = s
    res[0] = x.ctypes.data
    res[1] = dual.ctypes.data
    rv = res.view(np.int32)
    rv[8] = 0
    _quadprog(res.ctypes.data, prob.ctypes.data, settings.ctypes.data)  # type: ignore[call-overload]
    flag = int(rv[8])
    dual_len[0] = m if flag >= 1 else -1
    return flag


def _default_settings(lib: ctypes.CDLL) -> IntArray | None:
    """DAQP's default settings as the struct bytes, None if they do not read back as
    DAQP 0.11's defaults (a different struct)."""
    buf = np.zeros(SETTINGS_WORDS, dtype=np.int64)
    lib.daqp_default_settings.restype = None
    lib.daqp_default_settings.argtypes = [ctypes.c_void_p]
    lib.daqp_default_settings(buf.ctypes.data)
    d, i = buf.view(np.float64), buf.view(np.int32)
    expected_d = {0: 1e-6, 1: 1e-12, 2: 1e-11, 3: 1e-8, 4: 1e-14, 6: 1e30, 7: -1e-6, 8: -1.0}
    expected_d.update({9: 1e-6, 10: 0.0, 11: 0.0, 12: 3.7e-11, 13: 1e-9, 14: 0.0, 15: 0.0})
    expected_i = {10: 10, 11: 10000, 32: 0, 33: 1}
    ok = all(d[k] == v for k, v in expected_d.items()) and all(
        i[k] == v for k, v in expected_i.items()
    )
    return buf if ok else None


def _self_test(settings: IntArray) -> bool:
    """The native call equals ``daqp.solve`` bit for bit on seeded filter-like problems
    (boxes only, one or three rows, cold and warm)."""
    import daqp

    rng = np.random.default_rng(20261217)
    n, rows = 6, 3
    prob, res = np.zeros(PROB_WORDS, np.int64), np.zeros(RES_WORDS, np.int64)
    sense = np.zeros(n + rows, np.int32)
    dual, dual_len = np.zeros(n + rows), np.full(1, -1, np.int64)
    for trial in range(40):
        J = rng.normal(size=(3, n))
        H = 2.0 * (J.T @ J) + 2e-3 * np.eye(n)
        f = -2.0 * (J.T @ rng.normal(size=3)) * 5.0
        k = (0, 1, rows)[trial % 3]
        C = np.ascontiguousarray(rng.normal(size=(rows, n)))
        upper = np.concatenate([rng.uniform(0.5, 40.0, n), np.full(rows, 1e30)])[: n + k]
        lower = np.concatenate([-rng.uniform(0.5, 40.0, n), rng.normal(size=rows)])[: n + k]
        start = rng.normal(size=n + k) * (rng.uniform(size=n + k) < 0.4)
        warm = trial % 2 == 1
        x_ref, _, flag_ref, info = daqp.solve(
            H, f, C[:k], upper, lower, np.zeros(n + k, np.int32),
            dual_start=start if warm else None,
        )  # fmt: skip
        dual[: n + k] = start
        dual_len[0] = n + k if warm else -1
        x = np.empty(n)
        flag = native_solve(prob, res, settings, H, f, C, upper, lower, sense, x, dual, dual_len, k)
        if flag != flag_ref or flag < 1:
            return False
        if x.tobytes() != np.asarray(x_ref).tobytes():
            return False
        if dual[: n + k].tobytes() != np.asarray(info["lam"]).tobytes():
            return False
    return True


def load() -> IntArray | None:
    """The default ``DAQPSettings`` struct if the native call is enabled in this process,
    else None (the compiled step then solves through ``daqp.solve``). Checked once; the
    kernels' symbol is registered either way (DAQP's function, or the no-op)."""
    if "settings" in _STATE:
        return _STATE["settings"]  # type: ignore[return-value]
    settings = None
    if os.environ.get(NATIVE_ENV, "1").strip() != "0":
        settings = _enable()
    if "symbol" not in _STATE:
        address = ctypes.cast(_NOOP, ctypes.c_void_p).value
        assert address is not None
        llvm.add_symbol(SYMBOL, address)
        _STATE["symbol"] = "noop"
    _STATE["settings"] = settings
    return settings


def _enable() -> IntArray | None:
    import daqp

    try:
        version = metadata.version("daqp")
    except metadata.PackageNotFoundError:
        return None
    if version not in ABI_VERSIONS or ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    try:
        lib = ctypes.CDLL(daqp.__file__)
        address = ctypes.cast(lib.daqp_quadprog, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None
    settings = _default_settings(lib)
    if settings is None or address is None:
        return None
    llvm.add_symbol(SYMBOL, address)
    _STATE["symbol"] = "daqp"
    # A failed self-test leaves the symbol DAQP's (never called: the settings are None).
    return settings if _self_test(settings) else None
