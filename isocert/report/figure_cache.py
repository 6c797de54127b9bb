"""Figures that depend only on their inputs, kept on disk by content hash and copied, not redrawn.

The paper's Figs. 1, 3 and 4 of a pair (``isocert.report.figures_safeset``) are functions of the
pair's safe-set parameters and covering alone, and drawing them with matplotlib took 38 % of
``isocert simulate`` (about 3 s of CPU). The first draw of a figure is stored; a later one
with the same inputs is a copy of the stored files.

- **The key** is the SHA-256 of everything the drawing reads: the figure's name, every field
  of ``SafeSetParams`` (floats by ``repr``, which round-trips exactly), the covering's arrays
  (their bytes), the source files of the drawing code and of the functions its titles call
  (a change of the code is a new key), and the versions of matplotlib and NumPy.
- **The files** live in ``<covering store>/figures/v<VERSION>/<key>/`` with ``hashes.json``
  (SHA-256 of each file). A stored set whose files are missing or do not match their hashes
  (truncated, edited) is drawn again and replaced, never copied; a store that cannot be
  written is skipped (the figure is drawn as before). ``ISOCERT_CACHE_DIR=off`` or
  ``ISOCERT_FIGURE_STORE=off`` turns it off.
- Only figures are kept: no check and no number of a verdict comes from this store.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

import numpy as np

from isocert.safety.covering import Covering
from isocert.safety.safeset import SafeSetParams

#: Bump when the stored layout changes: older sets are then ignored.
VERSION = 1

SafeSetFigure = Callable[[SafeSetParams, Covering, Path], tuple[Path, Path]]


def default_dir() -> Path | None:
    """``figures`` in the covering store's folder (``isocert.store.default_cache_dir``);
    None when that store is off, or ISOCERT_FIGURE_STORE=off (every figure drawn)."""
    from isocert.store import default_cache_dir

    if os.environ.get("ISOCERT_FIGURE_STORE", "").lower() in ("off", "0", "none"):
        return None
    base = default_cache_dir()
    return None if base is None else base / "figures"


@functools.cache
def _matplotlib_version() -> str:
    """matplotlib's version from its metadata (importing it takes ~0.15-0.3 s)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("matplotlib")
    except PackageNotFoundError:
        return "not installed"


def _source_digest(modules: Sequence[ModuleType]) -> str:
    h = hashlib.sha256()
    for m in modules:
        path = getattr(m, "__file__", None)
        h.update(str(m.__name__).encode())
        h.update(Path(path).read_bytes() if path else b"<no source>")
    return h.hexdigest()


def figure_key(name: str, p: SafeSetParams, cov: Covering, code: str) -> str:
    """The content hash of figure ``name`` of (``p``, ``cov``) drawn by code of digest
    ``code``."""
    h = hashlib.sha256()
    fields = {f.name: repr(getattr(p, f.name)) for f in dataclasses.fields(p)}
    head = {
        "version": VERSION,
        "figure": name,
        "params": fields,
        "n": cov.n,
        "code": code,
        "matplotlib": _matplotlib_version(),
        "numpy": np.__version__,
    }
    h.update(json.dumps(head, sort_keys=True).encode())
    for arr in (cov.D, cov.V, cov.a, cov.b):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.hexdigest()


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _recorded(entry: Path) -> list[str]:
    """The files of the set in ``entry``, in the order drawn, if every one is there and
    matches its recorded hash; [] otherwise (absent, truncated, edited, foreign)."""
    try:
        record = json.loads((entry / "hashes.json").read_text(encoding="utf-8"))
        if not isinstance(record, list) or not record:
            return []
        names = []
        for item in record:
            name, digest = item
            if not isinstance(name, str) or Path(name).name != name or name.startswith("."):
                return []
            if name == "hashes.json" or _digest(entry / name) != digest:
                return []
            names.append(name)
        return names
    except (OSError, ValueError, TypeError):
        return []


def _store(entry: Path, files: Sequence[Path]) -> None:
    """Copy ``files`` into ``entry`` whole (a temporary folder renamed into place);
    skipped when the folder cannot be written."""
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=entry.parent))
    except OSError:
        return
    try:
        for f in files:
            shutil.copyfile(f, tmp / f.name)
        record = [[f.name, _digest(tmp / f.name)] for f in files]
        (tmp / "hashes.json").write_text(json.dumps(record, indent=1), encoding="utf-8")
        if entry.exists():  # a broken set: replaced (a whole one is never overwritten)
            shutil.rmtree(entry, ignore_errors=True)
        os.rename(tmp, entry)
    except OSError:  # another process stored it first, or the store is read-only
        pass
    finally:
        with contextlib.suppress(OSError):
            if tmp.exists():
                shutil.rmtree(tmp)


def cached_files(
    store: Path | None, key: str, folder: Path, draw: Callable[[], Sequence[Path]]
) -> list[Path]:
    """The files ``draw()`` writes into ``folder``, copied from ``store`` when a whole set of
    ``key`` is there (else drawn and stored); ``store`` None: always drawn."""
    if store is None:
        return list(draw())
    entry = store / f"v{VERSION}" / key
    names = _recorded(entry)
    if names:
        folder.mkdir(parents=True, exist_ok=True)
        for n in names:
            shutil.copyfile(entry / n, folder / n)
        return [folder / n for n in names]
    files = list(draw())
    if all(f.parent == folder and f.is_file() for f in files):
        _store(entry, files)
    return files


def cached(
    make: SafeSetFigure,
    p: SafeSetParams,
    cov: Covering,
    folder: Path,
    *,
    code: str,
    store: Path | None,
) -> tuple[Path, Path]:
    """``make(p, cov, folder)``, or a copy of its stored files when drawn before with the same
    inputs (``code``: the digest of the drawing code, :func:`code_digest`); ``store`` None:
    drawn, never stored. Returns the paths ``make`` returns (PNG, SVG)."""
    if store is None:
        return make(p, cov, folder)
    key = figure_key(make.__name__, p, cov, code)
    files = cached_files(store, key, folder, lambda: make(p, cov, folder))
    if len(files) != 2:  # not what a safe-set figure writes: drawn again, not trusted
        return make(p, cov, folder)
    return files[0], files[1]


def image_key(name: str, images: Sequence[object], text: str, code: str) -> str:
    """The content hash of a figure drawn from ``images`` (arrays) and ``text``."""
    h = hashlib.sha256()
    head = {"version": VERSION, "figure": name, "text": text, "code": code,
            "matplotlib": _matplotlib_version(), "numpy": np.__version__}  # fmt: skip
    h.update(json.dumps(head, sort_keys=True).encode())
    for image in images:
        arr = np.ascontiguousarray(image)
        h.update(f"{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def code_digest(*extra: ModuleType) -> str:
    """The digest of the code a safe-set figure's pixels and titles come from (and of the
    modules ``extra``)."""
    from isocert.report import figure_cache, figures_safeset
    from isocert.safety import covering, safeset

    return _source_digest([figures_safeset, covering, safeset, figure_cache, *extra])
