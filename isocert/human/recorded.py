"""Recorded human motion: readers (Vicon CSV, generic CSV; BVH in :mod:`isocert.human.bvh`,
C3D in :mod:`isocert.human.c3d`) and playback in the cell.

Readers return a :class:`RecordedTake` (:mod:`isocert.human.take`): per-segment
positions in m on the take's frame times, with NaN where the tracker lost the segment
(never zero). :func:`map_segments` picks the segments that stand for the cell's body
regions and turns the take into a :class:`RecordedMotion` source:

1. gaps (runs of missing frames) are filled by shape-preserving cubic (PCHIP) or linear
   interpolation between the tracked frames around them (held at the first / last tracked
   position at the take's ends); gaps longer than ``max_gap_s`` are filled the same way
   but flagged: ``valid`` is False there;
2. each coordinate is fitted with a cubic smoothing spline (``scipy.interpolate.
   make_smoothing_spline``) with ``lam = 1 / (h (2 pi f_c)^4)``, h the frame period: a
   zero-phase low-pass of gain ``1 / (1 + (f / f_c)^4)`` (0.5 at the cutoff f_c);
3. the spline and its first two derivatives are evaluated at the control times mapped to
   take time by the :class:`~isocert.human.motion.Placement`, so position, velocity and
   acceleration are consistent (velocity is the exact derivative of position);
4. beyond the take's end the last position is held (velocity and acceleration 0), or the
   take loops (a position jump at the seam, reported in the description);
5. the take is checked for plausibility (:mod:`isocert.human.plausibility`): marker
   spread and speeds; the record travels with the motion.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

if TYPE_CHECKING:  # scipy.interpolate is imported where a take is read (~0.1 s, with scipy)
    from scipy.interpolate import BSpline

from isocert.errors import CellError, ModelError
from isocert.human.motion import (
    BoolArray,
    FloatArray,
    GapReport,
    MotionArrays,
    Placement,
    flagged_intervals,
)
from isocert.human.plausibility import Plausibility, assess, raw_window_speed, segment_speed
from isocert.human.source_file import quote_name, read_motion_text
from isocert.human.take import UNIT_TO_M, RecordedTake, Unit

DEFAULT_SMOOTHING_HZ = 8.0
"""Cutoff of the smoothing spline, Hz: gain 0.98 at 3 Hz, 0.5 at 8 Hz. Voluntary arm
motion lies below it (6 Hz is the usual cutoff for marker data, Winter, Biomechanics and
Motor Control of Human Movement); raise it for impacts."""
MIN_FRAMES = 5


# ----------------------------------------------------------------------------- readers


def _read_text(path: Path, what: str) -> str:
    return read_motion_text(path, what)


def _to_float(
    cells: list[list[str]], path: Path, lines: list[int], labels: list[str]
) -> FloatArray:
    """Strings (F, C) -> floats; empty cells -> NaN; anything else unparsable -> CellError."""
    out = np.full((len(cells), len(labels)), np.nan)
    for r, row in enumerate(cells):
        for c, cell in enumerate(row):
            text = cell.strip()
            if text == "":
                continue
            try:
                out[r, c] = float(text)
            except ValueError:
                raise CellError(
                    str(path),
                    f"line {lines[r]}, column {quote_name(labels[c])}",
                    "a number or an empty cell (a tracking gap)",
                ) from None
    return out


#: Vicon takes parsed in this process, by the path as given and the file's whole text: a
#: stress test replays one take in every sample, and parsing it costs ~0.05 s against ~1 ms
#: to read it. A ``RecordedTake`` is immutable (frozen, read-only arrays); only takes that
#: parsed are kept, and a file whose text changed is parsed again.
_VICON_TAKES: dict[tuple[str, str], RecordedTake] = {}
_VICON_TAKES_MAX = 4


def read_vicon_csv(path: str | Path) -> RecordedTake:
    """``read_vicon_file``, remembered per process by path and content (above)."""
    path = Path(path)
    text = _read_text(path, "Vicon CSV")
    key = (str(path), text)
    take = _VICON_TAKES.get(key)
    if take is None:
        take = _parse_vicon(path, text)
        if len(_VICON_TAKES) >= _VICON_TAKES_MAX:
            _VICON_TAKES.pop(next(iter(_VICON_TAKES)))
        _VICON_TAKES[key] = take
    return take


def read_vicon_file(path: str | Path) -> RecordedTake:
    """Read a Vicon Nexus "Global Angle" CSV export (positions only; rotations ignored).

    Layout: line 1 ``Objects`` (a UTF-8 byte-order mark is allowed), line 2 the frame
    rate, line 3 segment names every six columns (``Global Angle right_hand:right_hand``
    -> ``right_hand``), line 4 column names (``Frame, Sub Frame``, then ``RX..TZ``),
    line 5 units (the TX/TY/TZ unit, m, cm or mm, is read from it), then one row per
    frame. Empty cells are tracking gaps and become NaN. Frame times are
    ``(frame - first frame) / rate``.
    """
    path = Path(path)
    return _parse_vicon(path, _read_text(path, "Vicon CSV"))


def _parse_vicon(path: Path, text: str) -> RecordedTake:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows or not rows[0] or rows[0][0].strip() != "Objects":
        raise CellError(
            str(path),
            "line 1",
            "'Objects', the first line of a Vicon Global Angle CSV export (this file does "
            "not start with it)",
        )
    if len(rows) < 6:
        raise CellError(
            str(path),
            f"line {len(rows) + 1}",
            f"5 header lines and at least one frame; the file ends after line {len(rows)}",
        )
    try:
        rate = float(rows[1][0])
    except (IndexError, ValueError):
        raise CellError(str(path), "line 2", "the frame rate in Hz (a number)") from None
    if not (np.isfinite(rate) and rate > 0.0):
        raise CellError(str(path), "line 2", "a positive, finite frame rate in Hz")
    header, columns, units = rows[2], rows[3], rows[4]
    if columns[:2] != ["Frame", "Sub Frame"]:
        raise CellError(str(path), "line 4", "column names starting 'Frame, Sub Frame'")
    width = len(columns)
    names: list[str] = []
    xyz: list[int] = []
    factors: list[float] = []
    for start in range(2, width, 6):
        label = header[start].strip() if start < len(header) else ""
        if not label:
            raise CellError(
                str(path),
                f"line 3, column {start + 1}",
                "a segment name every six columns from column 3",
            )
        name = label.removeprefix("Global Angle ").split(":")[-1].strip()
        block = [c.strip() for c in columns[start : start + 6]]
        for axis in ("TX", "TY", "TZ"):
            if axis not in block:
                raise CellError(
                    str(path),
                    f"line 4, columns {start + 1}-{start + 6} ({quote_name(name)})",
                    f"a {axis} column among the segment's six columns",
                )
            col = start + block.index(axis)
            unit = units[col].strip() if col < len(units) else ""
            if unit not in UNIT_TO_M:
                raise CellError(
                    str(path),
                    f"line 5, column {col + 1} ({quote_name(name)} {axis})",
                    "a length unit: m, cm or mm",
                )
            xyz.append(col)
            factors.append(UNIT_TO_M[unit])
        if name in names:
            raise CellError(
                str(path), "line 3", f"unique segment names; {quote_name(name)} appears twice"
            )
        names.append(name)
    body = [(i + 6, r) for i, r in enumerate(rows[5:]) if any(c.strip() for c in r)]
    for line, r in body:
        if any(c.strip() for c in r[width:]):
            raise CellError(
                str(path), f"line {line}", f"at most {width} columns (as on line 4), got {len(r)}"
            )
        if len(r) < width:
            # A Vicon export keeps every column (a gap is an empty cell); a short row is a
            # truncated or damaged file, whose last number may itself be cut short.
            raise CellError(
                str(path),
                f"line {line}",
                f"{width} columns (as on line 4), got {len(r)}: a truncated or damaged file "
                "(an untracked segment keeps its empty cells)",
            )
    padded = [(line, r + [""] * (width - len(r))) for line, r in body]
    frame_cells = [[r[0]] for _, r in padded]
    lines = [line for line, _ in padded]
    frames = _to_float(frame_cells, path, lines, ["Frame"])[:, 0]
    if np.isnan(frames).any() or np.any(np.diff(frames) <= 0) or np.any(frames % 1.0 != 0.0):
        raise CellError(
            str(path), "column Frame", "strictly increasing whole frame numbers in every data row"
        )
    labels = [f"{n} {a}" for n in names for a in ("TX", "TY", "TZ")]
    rows_read = _to_float([[r[c] for c in xyz] for _, r in padded], path, lines, labels)
    # frame numbers missing from the file are gaps too
    index = (frames - frames[0]).astype(np.int64)
    values = np.full((int(index[-1]) + 1, len(labels)), np.nan)
    values[index] = rows_read * np.array(factors)
    segments = {n: values[:, 3 * k : 3 * k + 3] for k, n in enumerate(names)}
    t = np.arange(len(values), dtype=np.float64) / rate
    unit_text = ", ".join(sorted({u for u, f in UNIT_TO_M.items() if f in factors}))
    return RecordedTake(
        rate,
        t,
        segments,
        f"{path} (Vicon CSV, {len(t)} frames at {rate:g} Hz)",
        unit=f"{unit_text} (line 5 of the file)",
        conventions="Vicon: Z up, positions in the tracker frame, rotations ignored",
    )


def read_generic_csv(
    path: str | Path,
    *,
    columns: Mapping[str, tuple[str, str, str]],
    time_column: str | None = None,
    rate_hz: float | None = None,
    unit: Unit = "m",
    delimiter: str = ",",
) -> RecordedTake:
    """Read positions from a CSV with one header line and one row per frame.

    ``columns`` maps each point name to its (x, y, z) column names; ``unit`` is their
    length unit. Give either ``time_column`` (seconds) or ``rate_hz`` (frames equally
    spaced from t = 0). Empty cells (and ``nan``) are tracking gaps.
    """
    path = Path(path)
    if (time_column is None) == (rate_hz is None):
        raise ModelError("read_generic_csv needs exactly one of time_column (s) or rate_hz (Hz)")
    if unit not in UNIT_TO_M:
        raise ModelError(f"unit must be one of {sorted(UNIT_TO_M)}, got {unit!r}")
    if not columns:
        raise ModelError("read_generic_csv needs at least one point in columns = {name: (x, y, z)}")
    rows = list(csv.reader(io.StringIO(_read_text(path, "CSV")), delimiter=delimiter))
    if len(rows) < 2:
        raise CellError(str(path), "", "a header line and at least one data row")
    header = [h.strip() for h in rows[0]]
    wanted = [c for cols in columns.values() for c in cols] + ([time_column] if time_column else [])
    missing = [c for c in wanted if c not in header]
    if missing:
        raise CellError(
            str(path),
            "line 1",
            f"header columns named {', '.join(quote_name(m) for m in missing[:10])} "
            f"(as in the cell's columns / time_column); {len(missing)} not found",
        )
    body = [
        (n + 2, r + [""] * (len(header) - len(r)))
        for n, r in enumerate(rows[1:])
        if any(c.strip() for c in r)
    ]
    idx = [header.index(c) for c in wanted]
    values = _to_float([[r[i] for i in idx] for _, r in body], path, [n for n, _ in body], wanted)
    if time_column is not None:
        t = values[:, -1]
        if np.isnan(t).any() or np.any(np.diff(t) <= 0.0):
            raise CellError(
                str(path), f"column {time_column}", "strictly increasing times (s) in every row"
            )
        rate = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        values = values[:, :-1]
    else:
        rate = float(rate_hz) if rate_hz is not None else 0.0
        if not (np.isfinite(rate) and rate > 0.0):
            raise ModelError(f"rate_hz must be a positive frame rate in Hz, got {rate_hz!r}")
        t = np.arange(len(values)) / rate
    values = values * UNIT_TO_M[unit]
    segments = {n: values[:, 3 * k : 3 * k + 3] for k, n in enumerate(columns)}
    return RecordedTake(
        rate,
        t,
        segments,
        f"{path} (CSV, {len(t)} frames, ~{rate:g} Hz, {unit})",
        unit=f"{unit} (the cell's `unit`, default m)",
        conventions="CSV: axes as in the file (isocert is Z up)",
    )


# ----------------------------------------------------------------------------- playback


class UnknownSegmentError(ModelError):
    """A region mapped to a segment the take does not have; ``key`` is the cell key under
    ``human.motion`` (``segments.<region>``)."""

    def __init__(self, message: str, key: str) -> None:
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class _Segment:
    """One mapped segment, gap-filled; its flagged take-time intervals (open)."""

    report: GapReport
    flagged: tuple[tuple[float, float], ...]
    filled: FloatArray  # (F, 3) m, take frame


def _gap_fill(
    t: FloatArray,
    y: FloatArray,
    rate: float,
    max_gap_s: float,
    method: str,
    region: str,
    segment: str,
) -> _Segment:
    missing = np.isnan(y[:, 0])
    ok = np.flatnonzero(~missing)
    if len(ok) == 0:
        raise ModelError(
            f"segment {segment!r} (for region {region!r}) is never tracked in the take"
        )
    filled = y.copy()
    first, last = ok[0], ok[-1]
    filled[:first] = y[first]
    filled[last + 1 :] = y[last]
    interior = np.flatnonzero(missing[first : last + 1]) + first
    if len(interior):
        if method == "pchip":
            from scipy.interpolate import PchipInterpolator

            filled[interior] = PchipInterpolator(t[ok], y[ok], axis=0)(t[interior])
        else:
            filled[interior] = np.column_stack(
                [np.interp(t[interior], t[ok], y[ok, i]) for i in range(3)]
            )
    edges = np.diff(missing.astype(np.int8), prepend=0, append=0)
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    lengths = ends - starts + 1
    long_gap = lengths / rate > max_gap_s
    flagged = tuple(
        (float(t[a - 1]) if a > 0 else -np.inf, float(t[b + 1]) if b + 1 < len(t) else np.inf)
        for a, b in zip(starts[long_gap], ends[long_gap], strict=True)
    )
    adjacent = (~missing[1:]) & (~missing[:-1])
    step = np.linalg.norm(np.diff(y, axis=0), axis=1) / np.diff(t)
    report = GapReport(
        name=region,
        segment=segment,
        gaps=len(starts),
        missing_frames=int(missing.sum()),
        interpolated_frames=int(lengths[~long_gap].sum()),
        longest_gap_s=float(lengths.max() / rate) if len(lengths) else 0.0,
        max_raw_speed_mps=float(step[adjacent].max()) if adjacent.any() else 0.0,
    )
    return _Segment(report, flagged, filled)


@dataclass(frozen=True)
class RecordedMotion:
    """A take played in the cell (see the module docstring for the processing)."""

    names: tuple[str, ...]
    description: str
    placement: Placement
    take_start_s: float
    take_end_s: float
    loop_period_s: float | None  # None = hold beyond the end
    spline: BSpline  # take time -> (P * 3,) positions, m, take frame
    flagged: tuple[tuple[tuple[float, float], ...], ...]  # per point, take-time open intervals
    reports: tuple[GapReport, ...]
    plausibility: Plausibility

    def _take_time(self, t: FloatArray) -> tuple[FloatArray, BoolArray]:
        tau = self.placement.take_time(t, self.take_start_s)
        moving = self.placement.playing(t)  # before the delay the take holds its frame
        if self.loop_period_s is not None:
            tau = np.where(
                moving, self.take_start_s + np.mod(tau - self.take_start_s, self.loop_period_s), tau
            )
        else:
            moving &= tau <= self.take_end_s
        return np.clip(tau, self.take_start_s, self.take_end_s), moving

    def sample(self, t: FloatArray) -> MotionArrays:
        tau, moving = self._take_time(np.asarray(t, dtype=np.float64))
        T, P = len(tau), len(self.names)
        p = self.spline(tau).reshape(T, P, 3)
        v = self.spline(tau, nu=1).reshape(T, P, 3) * moving[:, None, None]
        a = self.spline(tau, nu=2).reshape(T, P, 3) * moving[:, None, None]
        valid = np.ones((T, P), dtype=bool)
        for i, intervals in enumerate(self.flagged):
            for lo, hi in intervals:
                valid[:, i] &= ~((tau > lo) & (tau < hi))
        place = self.placement
        return MotionArrays(place.position(p), place.velocity(v), place.acceleration(a), valid)

    def gap_reports(self, t: FloatArray, valid: BoolArray) -> tuple[GapReport, ...]:
        return tuple(
            replace(r, flagged_s=flagged_intervals(t, valid[:, i]))
            for i, r in enumerate(self.reports)
        )


#: The gap fills and smoothing spline of recent takes, by the take (object), the mapping
#: and the fit's settings: they do not depend on the placement, which acts on the spline's
#: values (a stress test places one take anew in every sample; a fit is ~15 ms). Each entry
#: holds its take, so the id in its key cannot be reused while the entry lives.
_FITS: dict[tuple[Any, ...], tuple[RecordedTake, tuple[_Segment, ...], BSpline]] = {}
_FITS_MAX = 8


def _fit(
    take: RecordedTake,
    mapping: Mapping[str, str],
    max_gap_s: float,
    gap_fill: str,
    smoothing_hz: float,
) -> tuple[list[_Segment], BSpline]:
    """The filled segments of ``mapping`` and their smoothing spline (F, P * 3) over the
    take's frame times, remembered per process (``_FITS``)."""
    key = (id(take), tuple(mapping.items()), float(max_gap_s), gap_fill, float(smoothing_hz))
    hit = _FITS.get(key)
    if hit is not None and hit[0] is take:
        return list(hit[1]), hit[2]
    t = np.asarray(take.t)
    parts = [
        _gap_fill(t, take.segments[s], take.rate_hz, max_gap_s, gap_fill, r, s)
        for r, s in mapping.items()
    ]
    stacked = np.concatenate([p.filled for p in parts], axis=1)  # (F, P * 3)
    from scipy.interpolate import make_smoothing_spline

    lam = 1.0 / ((1.0 / take.rate_hz) * (2.0 * np.pi * smoothing_hz) ** 4)
    spline = make_smoothing_spline(t, stacked, lam=lam)
    for p in parts:  # shared by later calls: read-only
        p.filled.setflags(write=False)
    if len(_FITS) >= _FITS_MAX:
        _FITS.pop(next(iter(_FITS)))
    _FITS[key] = (take, tuple(parts), spline)
    return parts, spline


def map_segments(
    take: RecordedTake,
    mapping: Mapping[str, str],
    placement: Placement | None = None,
    *,
    max_gap_s: float = 0.1,
    gap_fill: Literal["pchip", "linear"] = "pchip",
    smoothing_hz: float = DEFAULT_SMOOTHING_HZ,
    beyond_end: Literal["hold", "loop"] = "hold",
) -> RecordedMotion:
    """Play segments of ``take`` as the cell's body regions.

    Args:
        mapping: region id -> segment name of the take (e.g. ``{"hand": "right_hand"}``).
        placement: where and how fast the take plays (default: as recorded).
        max_gap_s: gaps up to this long (missing frames / frame rate, s) are interpolated
            and trusted; longer ones are interpolated but flagged (``valid`` False).
        gap_fill: ``"pchip"`` (shape-preserving cubic, no overshoot) or ``"linear"``.
        smoothing_hz: cutoff of the smoothing spline, Hz (up to half the frame rate).
        beyond_end: ``"hold"`` the last position (velocity 0) or ``"loop"`` the take.
    """
    placement = placement or Placement()
    if not mapping:
        raise ModelError("map_segments needs at least one region -> segment pair")
    unknown = sorted({s for s in mapping.values() if s not in take.segments})
    if unknown:
        first = next(r for r, s in mapping.items() if s in unknown)
        raise UnknownSegmentError(
            f"{take.source}: unknown segment(s) {unknown}; "
            f"available: {', '.join(sorted(take.segments))}",
            key=f"segments.{re.sub(r'[.]s[0-9]+$', '', first)}",  # a chain's sphere: its region
        )
    if not (np.isfinite(max_gap_s) and max_gap_s >= 0.0):
        raise ModelError(f"max_gap_s must be a non-negative number of seconds, got {max_gap_s!r}")
    if gap_fill not in ("pchip", "linear"):
        raise ModelError(f"gap_fill must be 'pchip' or 'linear', got {gap_fill!r}")
    if beyond_end not in ("hold", "loop"):
        raise ModelError(f"beyond_end must be 'hold' or 'loop', got {beyond_end!r}")
    nyquist = take.rate_hz / 2.0
    if not (np.isfinite(smoothing_hz) and 0.0 < smoothing_hz <= nyquist):
        raise ModelError(
            f"smoothing_hz must be in (0, {nyquist:g}] Hz (half the frame rate), "
            f"got {smoothing_hz!r}"
        )
    if len(take.t) < MIN_FRAMES:
        raise ModelError(
            f"{take.source}: at least {MIN_FRAMES} frames are needed to fit a spline, "
            f"got {len(take.t)}"
        )
    if placement.start_at_s >= take.duration_s:
        raise ModelError(
            f"{take.source}: placement start_at ({placement.start_at_s:g} s) must be less than "
            f"the take's duration ({take.duration_s:g} s)"
        )
    t = np.asarray(take.t)
    parts, spline = _fit(take, mapping, max_gap_s, gap_fill, smoothing_hz)
    scale = placement.scale * placement.time_scale
    plausibility = _plausibility(take, mapping, parts, spline, placement)
    reports = tuple(
        replace(p.report, max_raw_speed_mps=p.report.max_raw_speed_mps * scale) for p in parts
    )
    period = take.duration_s + 1.0 / take.rate_hz if beyond_end == "loop" else None
    seam = ""
    if period is not None:
        jumps = [float(np.linalg.norm(p.filled[-1] - p.filled[0])) * placement.scale for p in parts]
        seam = f", looped every {period:g} s (seam jump up to {max(jumps):.3f} m)"
    pairs = ", ".join(f"{r}<-{s}" for r, s in mapping.items())
    seam = seam or ", last position held after the end"
    conventions = f"; {take.conventions}" if take.conventions else ""
    text = (
        f"{take.source}{conventions}; unit {take.unit}: {pairs}; {placement.describe()}; "
        f"gaps <= {max_gap_s} s filled "
        f"({gap_fill}), longer flagged; smoothing spline {smoothing_hz:g} Hz{seam}"
    )
    return RecordedMotion(
        names=tuple(mapping),
        description=text,
        placement=placement,
        take_start_s=float(t[0]),
        take_end_s=float(t[-1]),
        loop_period_s=period,
        spline=spline,
        flagged=tuple(p.flagged for p in parts),
        reports=reports,
        plausibility=plausibility,
    )


def _plausibility(
    take: RecordedTake,
    mapping: Mapping[str, str],
    parts: list[_Segment],
    spline: BSpline,
    placement: Placement,
) -> Plausibility:
    """Speeds of the mapped segments at the frame times (smoothed, after placement; long
    gaps left out) and the take's marker spread, checked by :func:`assess`."""
    t = np.asarray(take.t)
    velocity = spline(t, nu=1).reshape(len(t), len(parts), 3)
    speed = np.linalg.norm(velocity, axis=2) * (placement.scale * placement.time_scale)
    speeds = []
    for i, (segment, part) in enumerate(zip(mapping.values(), parts, strict=True)):
        trusted = np.ones(len(t), dtype=bool)
        for lo, hi in part.flagged:
            trusted &= ~((t > lo) & (t < hi))
        raw = raw_window_speed(t, np.asarray(take.segments[segment])) * (
            placement.scale * placement.time_scale
        )
        speeds.append(segment_speed(segment, t, speed[:, i], trusted, raw))
    unique = {s.segment: s for s in speeds}  # two regions on one segment: one record
    return assess(
        take.source, take.unit, take.segments, tuple(unique.values()), scale=placement.scale
    )


# Re-exported: the BVH reader lives in its own module.
from isocert.human.bvh import read_bvh  # noqa: E402

__all__ = [
    "DEFAULT_SMOOTHING_HZ",
    "UNIT_TO_M",
    "RecordedMotion",
    "RecordedTake",
    "Unit",
    "map_segments",
    "read_bvh",
    "read_generic_csv",
    "read_vicon_csv",
    "read_vicon_file",
]
