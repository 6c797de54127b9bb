"""The adaptive safe set S in the (d, v_rel) plane (paper Section III-A; docs/method.md section 4).

    S = { 0 <= d <= d_max,  v <= v_up,  v >= -B(d) }
    B(d) = max( v_PFL, min( v_cap, c(d) ) )

d [m] is the surface distance of one robot/human pair, v [m/s] the relative velocity along
u_s (negative = approaching). Braking curves c(d) [m/s]:

- ``paper``:     c(d) = v* + sqrt(2 a_max d)   (printed eq. 6; only v* = 0 is accepted)
- ``kinematic``: c(d) = sqrt(v*^2 + 2 a_max d)  (exact constant-deceleration braking to v*)

Kinds: ``paper`` caps the approach speed at the robot's own v_cap = v_max (Fig. 1);
``extended`` uses v_cap = v_max + v_h_max, the fastest closing speed a moving person can
add, so that a person walking into a slow robot far away is not reported outside S.

Two edges are real (d = 0 and v = -B(d)); d = d_max and v = v_up are artificial: they only
bound the region an ellipse covering has to describe (see ``isocert.safety.covering``).

Degenerate inputs, handled on purpose (docs/method.md section 3):

- a_max <= 0 (the robot cannot brake along u_s in this configuration): a_max is raised to
  the floor ``a_min`` (default 1e-6 m/s^2) and ``a_max_clipped`` is set. With such an a_max
  the braking curve reaches v_PFL + 1 mm/s only after ~0.5 m beyond the v_PFL point, so S
  is, for every practical purpose, |v| <= v_PFL near the person: the safe answer.
- v_max ~ 0: nothing is divided by v_max; the normalising speed is
  w = max(v_cap, v_PFL, W_FLOOR) (see ``SafeSetParams.v_norm``), never zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from isocert.errors import ModelError

Braking = Literal["paper", "kinematic"]
Kind = Literal["paper", "extended"]

#: Smallest braking acceleration along u_s [m/s^2]; a_max below it is clipped to it.
A_FLOOR = 1e-6
#: Smallest normalising speed [m/s]; keeps d_b = w^2 / (2 a_max) and v / w finite.
W_FLOOR = 1e-6
#: Default d_max in units of the braking distance from the cap speed, w^2 / (2 a_max).
#: The braking bound reaches its cap at <= 1 such unit, so 1.5 leaves a 50 % margin.
D_MAX_FACTOR = 1.5


@dataclass(frozen=True, slots=True)
class SafeSetParams:
    """Parameters of one safe set, SI units. Build it with ``make_safe_set``.

    Attributes:
        v_pfl: PFL speed limit of the body region [m/s], >= 0 (0 for skull/face).
        v_max: robot's maximum speed along u_s [m/s], eq. 12, >= 0.
        a_max: robot's braking acceleration along u_s [m/s^2], eq. 13, > 0 (after clipping).
        v_star: speed the braking curve brakes to [m/s].
        v_up: artificial upper velocity edge (separating motion) [m/s], > 0.
        d_max: artificial distance edge [m]; beyond it the pair is inactive.
        braking: braking curve, "paper" or "kinematic".
        kind: "paper" (cap v_max) or "extended" (cap v_max + v_h_max).
        v_h_max: the person's maximum speed [m/s], used by kind "extended".
        a_max_clipped: True when the a_max given was below the floor and was raised to it.
        d_max_raised: True when the d_max given was shorter than ``d_cap`` and was raised to it.
    """

    v_pfl: float
    v_max: float
    a_max: float
    v_star: float
    v_up: float
    d_max: float
    braking: Braking
    kind: Kind
    v_h_max: float
    a_max_clipped: bool
    d_max_raised: bool = False

    def __post_init__(self) -> None:
        # Built once per pair per control cycle: one cheap test first, details on failure.
        isf = math.isfinite
        if (
            isf(self.v_pfl + self.v_max + self.a_max + self.v_star + self.v_up + self.d_max)
            and isf(self.v_h_max)
            and self.v_pfl >= 0.0
            and self.v_max >= 0.0
            and self.v_h_max >= 0.0
            and 0.0 <= self.v_star <= self.v_pfl
            and self.a_max > 0.0
            and self.v_up > 0.0
            and self.braking in ("paper", "kinematic")
            and self.kind in ("paper", "extended")
            and (self.braking == "kinematic" or self.v_star == 0.0)
            and self.d_max > 0.0
            and self.d_max >= self.d_cap
        ):
            return
        self._explain()

    def _explain(self) -> None:
        """Raise the ModelError that says which value is wrong and how to fix it."""
        for name in ("v_pfl", "v_max", "a_max", "v_star", "v_up", "d_max", "v_h_max"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ModelError(f"safe set: {name} = {value!r} is not a finite number")
        for name in ("v_pfl", "v_max", "v_star", "v_h_max"):
            if getattr(self, name) < 0.0:
                raise ModelError(
                    f"safe set: {name} = {getattr(self, name)!r} m/s is negative; "
                    "speeds here are magnitudes along u_s, pass a value >= 0"
                )
        if self.braking not in ("paper", "kinematic"):
            raise ModelError(
                f"safe set: braking = {self.braking!r}; expected 'paper' or 'kinematic'"
            )
        if self.kind not in ("paper", "extended"):
            raise ModelError(f"safe set: kind = {self.kind!r}; expected 'paper' or 'extended'")
        if self.a_max <= 0.0:
            raise ModelError(
                f"safe set: a_max = {self.a_max!r} m/s^2 must be > 0; use make_safe_set, "
                "which clips a_max <= 0 to a small floor and flags it"
            )
        if self.braking == "paper" and self.v_star != 0.0:
            raise ModelError(
                f"safe set: braking 'paper' with v_star = {self.v_star!r} m/s > 0 is refused: "
                "the printed curve c(d) = v* + sqrt(2 a_max d) is the constant-deceleration "
                "braking distance only for v* = 0; for v* > 0 a robot on it reaches contact "
                "faster than v_PFL. Use braking 'kinematic' (c(d) = sqrt(v*^2 + 2 a_max d), "
                "exact for 0 <= v* <= v_PFL) or set v_star = 0"
            )
        if self.v_star > self.v_pfl:
            raise ModelError(
                f"safe set: v_star = {self.v_star!r} m/s exceeds v_PFL = {self.v_pfl!r} m/s; "
                "braking to a speed above v_PFL does not make contact permissible. "
                "Pass 0 <= v_star <= v_PFL"
            )
        if self.v_up <= 0.0:
            raise ModelError(
                f"safe set: v_up = {self.v_up!r} m/s must be > 0 (it bounds separating motion)"
            )
        if self.d_max > 0.0 and self.d_max >= self.d_cap:
            return  # valid: the fast test above only overflowed
        raise ModelError(
            f"safe set: d_max = {self.d_max!r} m must be > 0 and reach the distance "
            f"{self.d_cap!r} m at which the braking bound reaches its cap "
            f"{max(self.v_cap, self.v_pfl)!r} m/s; otherwise a robot at full speed at "
            "d_max is outside S. Raise d_max or leave it to the default"
        )

    @property
    def v_cap(self) -> float:
        """Cap of the approach speed [m/s]: v_max (kind paper) or v_max + v_h_max (extended)."""
        if self.kind == "extended":
            return self.v_max + self.v_h_max
        return self.v_max

    @property
    def v_norm(self) -> float:
        """Normalising speed w = max(v_cap, v_PFL, W_FLOOR) [m/s], the largest B(d) (or a floor)."""
        return max(self.v_cap, self.v_pfl, W_FLOOR)

    @property
    def d_brake(self) -> float:
        """Normalising distance d_b = w^2 / (2 a_max) [m]: braking distance from w."""
        w = self.v_norm
        return w * w / (2.0 * self.a_max)

    @property
    def d_cap(self) -> float:
        """Distance [m] beyond which B(d) is constant at max(v_PFL, v_cap)."""
        return _cap_distance(self.v_cap, self.v_pfl, self.v_star, self.a_max, self.braking)


def _cap_distance(cap: float, v_pfl: float, v_star: float, a: float, braking: str) -> float:
    """Distance [m] at which c(d) reaches cap (0 if the cap is not above v_PFL)."""
    if cap <= v_pfl:
        return 0.0
    if braking == "paper":
        return (cap - v_star) ** 2 / (2.0 * a)
    return (cap * cap - v_star * v_star) / (2.0 * a)


def make_safe_set(
    v_pfl: float,
    v_max: float,
    a_max: float,
    *,
    braking: Braking = "paper",
    v_star: float = 0.0,
    kind: Kind = "paper",
    v_h_max: float = 0.0,
    v_up: float | None = None,
    d_max: float | None = None,
    a_min: float = A_FLOOR,
) -> SafeSetParams:
    """Validate the bounds of one pair and build its safe set.

    Args:
        v_pfl: PFL speed limit [m/s] (0 for regions where transient contact is not allowed).
        v_max: robot speed bound along u_s [m/s] (eq. 12).
        a_max: robot braking bound along u_s [m/s^2] (eq. 13); values below ``a_min``
            (including <= 0) are clipped to ``a_min`` and flagged in ``a_max_clipped``.
        braking: "paper" (v_star must be 0) or "kinematic" (0 <= v_star <= v_pfl).
        v_star: target speed of the braking curve [m/s].
        kind: "paper" or "extended" (cap v_max + v_h_max).
        v_h_max: the person's maximum speed [m/s] (ISO 13855 uses 1.6 m/s walking).
        v_up: artificial upper velocity edge [m/s]; default w = max(v_cap, v_PFL).
        d_max: artificial distance edge [m]; default D_MAX_FACTOR * w^2 / (2 a_max), which
            is at least 1.5x the distance d_cap at which B reaches its cap. A d_max given
            shorter than d_cap is raised to d_cap and flagged in ``d_max_raised`` (at a shorter
            one a robot at full speed at d_max would be outside S; since a_max varies with the
            configuration, a fixed d_max can become too short mid-run, which is not an error).
        a_min: floor for a_max [m/s^2], > 0.

    Raises:
        ModelError: a non-finite or out-of-range value, or braking "paper" with v_star > 0.
    """
    if not (math.isfinite(a_min) and a_min > 0.0):
        raise ModelError(f"safe set: a_min = {a_min!r} m/s^2 must be a finite number > 0")
    if not math.isfinite(a_max):
        raise ModelError(f"safe set: a_max = {a_max!r} is not a finite number")
    clipped = a_max < a_min
    a = a_min if clipped else float(a_max)
    cap = v_max + v_h_max if kind == "extended" else v_max
    w = max(cap, v_pfl, W_FLOOR)
    raised = False
    if d_max is None:
        d_max = D_MAX_FACTOR * w * w / (2.0 * a)
    elif math.isfinite(d_max):
        # The same function as SafeSetParams.d_cap: a d_max raised to it is accepted there
        # (a sqrt-then-square recomputation rounded below it and was refused).
        d_cap = _cap_distance(cap, v_pfl, v_star, a, braking)
        if d_max < d_cap:
            d_max, raised = d_cap, True
    return SafeSetParams(
        v_pfl=float(v_pfl),
        v_max=float(v_max),
        a_max=a,
        v_star=float(v_star),
        v_up=float(w if v_up is None else v_up),
        d_max=float(d_max),
        braking=braking,
        kind=kind,
        v_h_max=float(v_h_max),
        a_max_clipped=clipped,
        d_max_raised=raised,
    )


def _finite(x: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"safe set: {name} contains non-finite values (NaN or inf)")
    return arr


def braking_bound(d: ArrayLike, p: SafeSetParams) -> NDArray[np.float64]:
    """B(d) [m/s] for distances d [m] (any shape; returns the same shape).

    B(d < 0) is taken as B(0): penetration is outside S anyway (edge d = 0).

    Raises:
        ModelError: d contains NaN or inf.
    """
    dd = np.maximum(_finite(d, "d"), 0.0)
    if p.braking == "paper":
        c = p.v_star + np.sqrt(2.0 * p.a_max * dd)
    else:
        c = np.sqrt(p.v_star * p.v_star + 2.0 * p.a_max * dd)
    out: NDArray[np.float64] = np.maximum(p.v_pfl, np.minimum(p.v_cap, c))
    return out


def in_safe_set(d: ArrayLike, v: ArrayLike, p: SafeSetParams) -> NDArray[np.bool_]:
    """Membership of states (d [m], v [m/s]) in S, broadcast; non-finite states are False."""
    dd = np.asarray(d, dtype=np.float64)
    vv = np.asarray(v, dtype=np.float64)
    ok = np.isfinite(dd) & np.isfinite(vv)
    dz = np.where(ok, dd, 0.0)
    vz = np.where(ok, vv, 0.0)
    inside = (dz >= 0.0) & (dz <= p.d_max) & (vz <= p.v_up) & (vz >= -braking_bound(dz, p))
    out: NDArray[np.bool_] = ok & inside
    return out


@dataclass(frozen=True)
class SafeSetState:
    """Where N states (d [m], v_rel [m/s]) lie, each against its own safe set. Arrays (N,).

    Attributes:
        active: d <= d_max of the state's set (the pair is near enough to be judged).
        bound_m_s: B(max(d, 0)) [m/s] of the state's set (B(0) = v_PFL in penetration).
        margin_m_s: v_rel + B(max(d, 0)) [m/s]: >= 0 on or above the braking edge.
        inside: active and v_rel >= -B(max(d, 0)): inside S by its real edges (d = 0 counts
            with B(0); v above the artificial edge v_up is separating, not unsafe).
    """

    active: NDArray[np.bool_]
    bound_m_s: NDArray[np.float64]
    margin_m_s: NDArray[np.float64]
    inside: NDArray[np.bool_]

    @property
    def outside(self) -> NDArray[np.bool_]:
        """Active and below the braking edge: v_rel < -B(max(d, 0)) (N,)."""
        out: NDArray[np.bool_] = self.active & ~self.inside
        return out


def safe_set_state(
    d_m: ArrayLike, v_rel_m_s: ArrayLike, sets: Sequence[SafeSetParams]
) -> SafeSetState:
    """ "Inside S" of N states, the i-th against ``sets[i]`` (its step's v_max, a_max): THE
    test the filter (which pairs are active), the run checks (steps outside S) and the
    report's phase portraits share. Same arithmetic as ``braking_bound`` element by element.

    Args:
        d_m: surface distances (N,) [m].
        v_rel_m_s: relative velocities along u_s (N,) [m/s], negative approaching.
        sets: N safe sets.

    Raises:
        ModelError: a non-finite d or v_rel (fail closed: such a state is never inactive),
            or shapes that do not agree with ``len(sets)``.
    """
    d = np.asarray(d_m, dtype=np.float64).reshape(-1) if np.ndim(d_m) <= 1 else None
    v = np.asarray(v_rel_m_s, dtype=np.float64).reshape(-1) if np.ndim(v_rel_m_s) <= 1 else None
    n = len(sets)
    if d is None or v is None or d.shape != (n,) or v.shape != (n,):
        raise ModelError(
            f"safe set state: d {np.shape(d_m)} and v_rel {np.shape(v_rel_m_s)} must both be "
            f"({n},), one state per safe set"
        )
    # A Python loop over the sets: P is small in the filter and the checks (per step), and
    # numpy's per-call overhead dominated a vectorised version (benchmarks/inside_s.py).
    # math.sqrt and numpy's sqrt are both correctly rounded: the same B as braking_bound.
    bound: list[float] = []
    margin: list[float] = []
    active: list[bool] = []
    inside: list[bool] = []
    sqrt, finite = math.sqrt, math.isfinite
    for p, di, vi in zip(sets, d.tolist(), v.tolist(), strict=True):
        if not (finite(di) and finite(vi)):
            name = "d" if not finite(di) else "v"
            raise ModelError(f"safe set: {name} contains non-finite values (NaN or inf)")
        x = di if di > 0.0 else 0.0
        a2x = 2.0 * p.a_max * x
        c = p.v_star + sqrt(a2x) if p.braking == "paper" else sqrt(p.v_star * p.v_star + a2x)
        b = max(p.v_pfl, min(p.v_cap, c))
        near = di <= p.d_max
        bound.append(b)
        margin.append(vi + b)
        active.append(near)
        inside.append(near and vi >= -b)
    return SafeSetState(
        np.array(active, dtype=bool),
        np.array(bound, dtype=np.float64),
        np.array(margin, dtype=np.float64),
        np.array(inside, dtype=bool),
    )


def safe_set_margin(d: ArrayLike, v: ArrayLike, p: SafeSetParams) -> NDArray[np.float64]:
    """Signed margin of states to the REAL edges of S (d = 0 and v = -B(d)), dimensionless.

    margin = min( d / d_b, (v + B(d)) / w ), with w = ``p.v_norm`` [m/s] and
    d_b = ``p.d_brake`` [m] (the normalised coordinates of ``isocert.safety.covering``).
    Positive strictly inside, 0 on a real edge, negative outside. The artificial edges
    d_max and v_up are ignored. Multiply the velocity term by w for a margin in m/s.

    Raises:
        ModelError: d or v contain NaN or inf.
    """
    dd = _finite(d, "d")
    vv = _finite(v, "v")
    out: NDArray[np.float64] = np.minimum(dd / p.d_brake, (vv + braking_bound(dd, p)) / p.v_norm)
    return out


def _bound_integral(p: SafeSetParams, x: float) -> float:
    """Integral of B(d) over [0, x] [m^2/s], closed form per piece."""
    a, vs, q, cap = p.a_max, p.v_star, p.v_pfl, p.v_cap
    if cap <= q:
        return q * x
    # c(d) is increasing: B = q on [0, d_q], c on [d_q, d_c], cap beyond d_c.
    if p.braking == "paper":
        d_q = max(q - vs, 0.0) ** 2 / (2.0 * a)

        def prim(t: float) -> float:
            return vs * t + (2.0 / 3.0) * math.sqrt(2.0 * a) * math.pow(t, 1.5)

    else:
        d_q = max(q * q - vs * vs, 0.0) / (2.0 * a)

        def prim(t: float) -> float:
            return math.pow(vs * vs + 2.0 * a * t, 1.5) / (3.0 * a)

    d_c = p.d_cap
    total = q * min(x, d_q)
    if x > d_q:
        hi = min(x, d_c)
        total += prim(hi) - prim(d_q)
    if x > d_c:
        total += cap * (x - d_c)
    return total


def safe_set_area(p: SafeSetParams) -> float:
    """Area of S [m * m/s]: integral over [0, d_max] of (v_up + B(d)), closed form."""
    return p.v_up * p.d_max + _bound_integral(p, p.d_max)
