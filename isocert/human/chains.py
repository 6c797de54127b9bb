"""Body segments as chains of spheres, and KTH-style takes of one CSV file per segment.

A region with a chain (``ChainSpec``, ``human.motion.segments``) stands for ``count`` spheres
of the region's radius whose centres are evenly spaced on the segment between its two ends,
both ends included: centre k = (1 - t_k) A + t_k B, t_k = k / (count - 1). Positions,
velocities and accelerations are linear in A and B, so each sphere's track is the same
interpolation of the ends' tracks (exact, no numerical differentiation). Each sphere is a
region of its own in the pairs and the checks, named ``<region id>.s<k>``.

No simulation, no report: the model layer resolves the counts (``chain_counts``), the motion
sources use ``add_chain_segments`` (recorded) or ``chain_offsets`` (synthetic, a segment that
moves rigidly with the motion's point).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from isocert.errors import ModelError
from isocert.human.recorded import read_generic_csv
from isocert.human.source_file import quote_name
from isocert.human.take import RecordedTake, Unit

FloatArray = NDArray[np.float64]


def sphere_id(region_id: str, k: int) -> str:
    """The name of sphere k of a chain region."""
    return f"{region_id}.s{k}"


def fractions(count: int) -> FloatArray:
    """t_k = k / (count - 1), k = 0..count-1 (count >= 2): where the centres sit on A -> B."""
    if count < 2:
        raise ModelError(f"a chain needs at least 2 spheres, got {count}")
    return np.linspace(0.0, 1.0, count)


def count_for_length(length_m: float, spacing_m: float) -> int:
    """Fewest spheres whose neighbouring centres are at most ``spacing_m`` apart on a segment
    of ``length_m`` (both ends included), at least 2."""
    if not (math.isfinite(length_m) and math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ModelError(f"chain length {length_m} m and spacing {spacing_m} m must be finite")
    return max(2, math.ceil(length_m / spacing_m - 1e-9) + 1)


def chain_offsets(
    start: Sequence[float], end: Sequence[float], count: int
) -> list[tuple[float, float, float]]:
    """Offsets (m) of the ``count`` centres of a rigid segment from ``start`` to ``end``."""
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    return [tuple(float(x) for x in (1.0 - t) * a + t * b) for t in fractions(count)]  # type: ignore[misc]


def add_chain_segments(
    take: RecordedTake, chains: Mapping[str, tuple[str, str, int]]
) -> tuple[RecordedTake, dict[str, str]]:
    """``take`` with one extra segment per chain sphere, and sphere id -> its segment name.

    ``chains``: region id -> (segment A, segment B, count). A sphere is untracked (NaN)
    wherever either end is."""
    segments: dict[str, FloatArray] = dict(take.segments)
    mapping: dict[str, str] = {}
    for rid, (a, b, count) in chains.items():
        unknown = [s for s in (a, b) if s not in take.segments]
        if unknown:
            raise ModelError(
                f"{take.source}: chain {quote_name(rid)} runs between segments of the take; "
                f"unknown: {', '.join(quote_name(u) for u in unknown)} (the take has "
                f"{', '.join(quote_name(s) for s in sorted(take.segments)[:12])})"
            )
        pa, pb = np.asarray(take.segments[a]), np.asarray(take.segments[b])
        for k, t in enumerate(fractions(count)):
            name = f"{a}..{b}@{k}/{count - 1}"
            segments[name] = (1.0 - t) * pa + t * pb
            mapping[sphere_id(rid, k)] = name
    return (
        RecordedTake(
            take.rate_hz,
            take.t,
            segments,
            take.source,
            unit=take.unit,
            conventions=take.conventions,
        ),
        mapping,
    )


def read_segment_files(
    files: Mapping[str, Path],
    *,
    columns: tuple[str, str, str],
    time_column: str | None,
    rate_hz: float | None,
    unit: Unit,
) -> RecordedTake:
    """One take from one CSV file per body segment (KTH style: a header line, then x, y, z
    and quaternion columns per frame; only ``columns`` are read). Every file must hold the
    same frames: the same count, and with ``time_column`` the same times (within 1 us)."""
    if time_column is None and rate_hz is None:
        raise ModelError("files: give rate_hz (Hz; KTH takes: 120) or time_column (s)")
    takes = {
        seg: read_generic_csv(
            path, columns={seg: columns}, time_column=time_column, rate_hz=rate_hz, unit=unit
        )
        for seg, path in files.items()
    }
    first_seg, first = next(iter(takes.items()))
    for seg, take in takes.items():
        same = len(take.t) == len(first.t) and np.allclose(take.t, first.t, rtol=0.0, atol=1e-6)
        if not same:
            raise ModelError(
                f"files.{seg}: {files[seg]} holds {len(take.t)} frames "
                f"({take.t[0]:g}-{take.t[-1]:g} s), {files[first_seg]} {len(first.t)} "
                f"({first.t[0]:g}-{first.t[-1]:g} s): every segment file must hold the same frames"
            )
    segments = {seg: take.segments[seg] for seg, take in takes.items()}
    names = ", ".join(f"{seg}: {Path(p).name}" for seg, p in files.items())
    return RecordedTake(
        first.rate_hz,
        first.t,
        segments,
        f"{len(files)} CSV files, one per segment ({names}; {len(first.t)} frames, "
        f"~{first.rate_hz:g} Hz, {unit})",
        unit=first.unit,
        conventions=first.conventions,
    )
