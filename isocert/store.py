"""The disk store of built coverings: IO kept out of ``isocert.safety.covering``.

One ``.npz`` per normalised covering, named by its cache key under ``v<STORE_VERSION>/``. A
stored covering is re-verified against the real edges of its shape on every load; an absent,
unreadable, foreign or failing file is rebuilt (never an error); a store that cannot be
written is skipped. ``CoveringCache(n, directory)`` reads and writes through ``DiskStore``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from isocert.files import atomic_open
from isocert.safety.covering import Key, NormalisedCovering, Shape, _readonly
from isocert.safety.covering_fit import _exact_outside as exact_outside
from isocert.safety.covering_fit import _geom as geom

#: Bump when the construction changes: older files are then ignored.
STORE_VERSION = 1
#: A stored covering of 1000 ellipses is ~40 kB; anything far larger is not one of ours.
_MAX_STORE_BYTES = 1 << 20


def default_cache_dir() -> Path | None:
    """Where built coverings are kept between runs: $ISOCERT_CACHE_DIR, else
    $XDG_CACHE_HOME/isocert/coverings (~/.cache/...). ISOCERT_CACHE_DIR=off disables it."""
    env = os.environ.get("ISOCERT_CACHE_DIR")
    if env is not None:
        return None if env.lower() in ("", "off", "none", "0") else Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "isocert" / "coverings"


def _file(directory: Path, key: Key) -> Path:
    name = "-".join(str(k) for k in key)
    return directory / f"v{STORE_VERSION}" / f"{name}.npz"


def load(directory: Path, key: Key) -> NormalisedCovering | None:
    """A stored covering, re-verified against the real edges of its shape; None if absent,
    unreadable or failing the check (then it is rebuilt: a cache is never trusted blindly)."""
    path = _file(directory, key)
    try:
        if not path.is_file() or path.stat().st_size > _MAX_STORE_BYTES:
            return None
        with np.load(path, allow_pickle=False) as z:
            D, V, a, b = (np.array(z[k], dtype=np.float64) for k in ("D", "V", "a", "b"))
            coverage_ = float(z["coverage"])
    except Exception:  # empty, truncated or foreign file: rebuild, never fail
        # (np.load raises EOFError on an empty file, zipfile.BadZipFile on a truncated one,
        # zlib.error, OSError, KeyError, ValueError...; EOFError would reach click as "Aborted!")
        return None
    if not math.isfinite(coverage_):
        return None
    if not (D.shape == V.shape == a.shape == b.shape == (key[0],)):
        return None
    if not all(np.all(np.isfinite(x)) for x in (D, V, a, b)) or np.any(a <= 0) or np.any(b <= 0):
        return None
    if exact_outside(geom(Shape.from_key(key)), D, V, a, b):
        return None
    return NormalisedCovering(
        D=_readonly(D), V=_readonly(V), a=_readonly(a), b=_readonly(b),
        key=key, coverage=coverage_, build_seconds=0.0,
    )  # fmt: skip


def save(directory: Path, nc: NormalisedCovering) -> None:
    """Write atomically; a cache that cannot be written is skipped, never an error."""
    path = _file(directory, nc.key)
    try:
        with atomic_open(path, "wb") as fh:
            np.savez(fh, D=nc.D, V=nc.V, a=nc.a, b=nc.b, coverage=nc.coverage)
    except OSError:
        return


@dataclass(frozen=True)
class DiskStore:
    """The ``CoveringStore`` of ``isocert.safety.covering`` in ``directory``."""

    directory: Path

    def load(self, key: Key) -> NormalisedCovering | None:
        """The stored covering of ``key``, re-verified; None when it must be (re)built."""
        return load(self.directory, key)

    def save(self, nc: NormalisedCovering) -> None:
        """Store ``nc`` atomically (skipped when the folder cannot be written)."""
        save(self.directory, nc)
