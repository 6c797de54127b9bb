"""Validators of command-line options, and the text of error messages.

Each validator returns the value or raises :class:`UsageError` naming the option and what
was expected; the CLI turns that into exit code 2. They run before any work starts, so that
a bad ``--out`` is refused before a ten-minute simulation, not after it.
"""

from __future__ import annotations

import math
import tempfile
import unicodedata
from collections.abc import Sequence
from pathlib import Path

from isocert.errors import UsageError

#: Bounds of the ZCBF gain gamma, 1/s (the cell schema uses the same).
GAMMA_MIN, GAMMA_MAX = 1e-3, 1e4
#: Largest seed (32-bit unsigned, as in the cell schema).
SEED_MAX = 2**32 - 1
#: Longest horizon accepted on the command line, s (the step budget applies as well).
DURATION_MAX_S = 1e5
#: Longest error message printed, characters.
MAX_MESSAGE_CHARS = 2000
SOLVERS = ("daqp", "cvxpy")

_CONTROL = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})


def gammas(values: Sequence[float]) -> list[float]:
    """--gamma: finite numbers in [GAMMA_MIN, GAMMA_MAX] 1/s."""
    out = [float(g) for g in values]
    for g in out:
        if not (math.isfinite(g) and GAMMA_MIN <= g <= GAMMA_MAX):
            raise UsageError(
                "--gamma",
                f"values must be > 0 and finite: numbers from {GAMMA_MIN:g} to {GAMMA_MAX:g} "
                f"1/s, got {g!r}",
            )
    return out


def seed(value: int | None, option: str = "--seed") -> int | None:
    """--seed: an integer from 0 to SEED_MAX (None: the cell's)."""
    if value is not None and not 0 <= value <= SEED_MAX:
        raise UsageError(option, f"an integer from 0 to {SEED_MAX}, got {value}")
    return value


def duration(value: float | None, option: str = "--duration") -> float | None:
    """--duration: a finite horizon in (0, DURATION_MAX_S] s (None: the cell's)."""
    if value is not None and not (math.isfinite(value) and 0.0 < value <= DURATION_MAX_S):
        raise UsageError(
            option, f"a horizon greater than 0 s and at most {DURATION_MAX_S:g} s, got {value!r}"
        )
    return value


def solver(name: str) -> str:
    """--solver: one of SOLVERS."""
    if name not in SOLVERS:
        raise UsageError("--solver", f"one of {', '.join(SOLVERS)}, got {printable(name, 80)!r}")
    return name


def output_folder(path: Path, option: str = "--out") -> Path:
    """A folder that exists and is writable, or can be created in a writable folder."""
    _plain(path, option)
    if path.is_symlink():
        raise UsageError(
            option,
            f"{path} is a symbolic link; give the folder itself (isocert swaps its output "
            "folder in whole and does not replace a link)",
        )
    if path.exists():
        if not path.is_dir():
            raise UsageError(option, f"{path} is an existing file; give a folder")
        _probe(path, option, path)
        return path
    _probe(_existing_ancestor(path, option), option, path)
    return path


def output_file(path: Path | None, option: str) -> Path | None:
    """A file path that is not a folder, in a folder that is (or can be made) writable."""
    if path is None:
        return None
    _plain(path, option)
    if path.is_dir():
        raise UsageError(option, f"{path} is a folder; give a file path")
    if path.exists() and not path.is_file():
        raise UsageError(option, f"{path} exists and is not a regular file")
    parent = path.parent
    folder = parent if parent.is_dir() else _existing_ancestor(parent, option)
    _probe(folder, option, path)
    return path


def _plain(path: Path, option: str) -> None:
    bad = next((ch for ch in str(path) if unicodedata.category(ch) in _CONTROL), None)
    if bad is not None:
        raise UsageError(option, f"a path without control characters (found U+{ord(bad):04X})")


def _existing_ancestor(path: Path, option: str) -> Path:
    for parent in path.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise UsageError(option, f"{path}: {parent} is a file, not a folder")
            return parent
    raise UsageError(option, f"{path}: no existing folder above it")  # pragma: no cover


def _probe(folder: Path, option: str, path: Path) -> None:
    """Create and delete a file in ``folder``: permissions, read-only file systems and ACLs
    all show, for every user (os.access says yes to root on a read-only folder)."""
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".isocert-probe-"):
            pass
    except OSError as exc:
        raise UsageError(
            option, f"{path}: cannot write in {folder} ({exc.strerror or type(exc).__name__})"
        ) from None


def printable(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` safe for a terminal, on one line: control and format characters escaped
    (newline as \\n, ESC as \\x1b), at most ``limit`` characters (the rest counted)."""
    out = []
    for ch in text:
        if unicodedata.category(ch) in _CONTROL:
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    clean = "".join(out)
    if len(clean) > limit:
        clean = f"{clean[:limit]}… ({len(clean) - limit} more characters)"
    return clean
