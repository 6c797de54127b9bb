"""The disk store of built coverings: IO kept out of ``isocert.safety.covering``.

One ``.npz`` per normalised covering, named by its cache key under ``v<STORE_VERSION>/``. A
stored covering is re-verified against the real edges of its shape on every load; an absent,
unreadable, foreign or failing file is rebuilt (never an error); a store that cannot be
written is skipped. ``CoveringCache(n, directory)`` reads and writes through ``DiskStore``.

Hints (``v<STORE_VERSION>/hints/<name>.json``): the keys an earlier ``isocert simulate`` of
the same cell and runs used, so the next one can read (and verify) them ahead, beside its
other start-up work (``isocert.jobs.simulate_prefetch``). A hint is never trusted for
anything else: a wrong or stale one only costs reading coverings that are not needed.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from isocert.errors import ModelError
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
    try:
        if exact_outside(geom(Shape.from_key(key)), D, V, a, b):
            return None
    except ModelError:  # samples that overflow: a file no build writes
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


#: A hint's name: lower-case hex (a content hash), nothing that could leave the folder.
_HINT_NAME = re.compile(r"[0-9a-f]{16,64}")
#: A hint lists at most this many keys (a cell's runs use about a hundred).
_MAX_HINT_KEYS = 4096


def _hint_file(directory: Path, name: str) -> Path:
    if not _HINT_NAME.fullmatch(name):
        raise ValueError(f"a hint name is 16-64 lower-case hex digits, got {name!r}")
    return directory / f"v{STORE_VERSION}" / "hints" / f"{name}.json"


def load_hint(directory: Path, name: str) -> list[Key]:
    """The keys saved under ``name`` (those an earlier simulation of the same cell used);
    [] if none or unreadable. A hint only says what to read first: every covering read
    because of it is verified as any other (``load``)."""
    try:
        path = _hint_file(directory, name)
        if not path.is_file() or path.stat().st_size > _MAX_STORE_BYTES:
            return []
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    keys: list[Key] = []
    for item in data if isinstance(data, list) else []:
        if not (isinstance(item, list) and len(item) == 7 and isinstance(item[1], str)):
            return []
        if not all(
            isinstance(x, int) and not isinstance(x, bool) for i, x in enumerate(item) if i != 1
        ):
            return []
        keys.append((item[0], item[1], item[2], item[3], item[4], item[5], item[6]))
    return keys[:_MAX_HINT_KEYS]


def save_hint(directory: Path, name: str, keys: list[Key]) -> None:
    """Save ``keys`` under ``name``, atomically; skipped when the folder cannot be written."""
    try:
        path = _hint_file(directory, name)
        with atomic_open(path, "w") as fh:
            fh.write(json.dumps([list(k) for k in keys[:_MAX_HINT_KEYS]]))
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

    def load_hint(self, name: str) -> list[Key]:
        """The keys saved under ``name`` ([] if none): what to read first."""
        return load_hint(self.directory, name)

    def save_hint(self, name: str, keys: list[Key]) -> None:
        """Save the keys a simulation used under ``name`` (skipped when not writable)."""
        save_hint(self.directory, name, keys)
