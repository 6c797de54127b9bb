"""A command owns its output folder: it writes a staging folder and swaps it in whole.

Why: a results folder is evidence. A FAIL run must never leave the PASS report of an
earlier run beside it, and an interrupted run must never leave a mix of two runs. So:

- every command that writes a results folder writes into a fresh staging folder beside it
  (``.<name>.staging-<pid>-<id>``) and, only when everything is written, swaps it in with
  one ``renameat2(RENAME_EXCHANGE)`` (Linux), or two renames where that call does not exist.
  A kill at any moment leaves the old complete set or the new complete set; a leftover of
  the two-rename fallback is put back by the next command (``recover``);
- ``manifest.json`` lists every file of the set with its SHA-256, the run id, the command,
  the isocert and dependency versions and the SHA-256 of the inputs; ``verify`` checks it
  before a folder is reported on, so a file changed, added or removed afterwards is caught;
- commands that add to a folder (``certify``, ``stress``) stage a copy of it (hard links:
  files are only ever replaced, never written in place) with their files added;
- a folder that exists and holds something other than an isocert result set (no
  ``manifest.json``) is never replaced: the user's files are not ours to delete.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import json
import os
import platform
import shutil
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from isocert import __version__
from isocert.errors import IsocertError
from isocert.files import atomic_write

MANIFEST = "manifest.json"
MANIFEST_VERSION = 1
#: Distributions whose versions go into every manifest.
DEPENDENCIES = (
    "numpy", "scipy", "pin", "pybullet", "daqp", "cvxpy", "clarabel", "pydantic", "weasyprint",
)  # fmt: skip
_RENAME_EXCHANGE = 2


class OutputError(IsocertError):
    """An output folder cannot be written, or a results folder fails its manifest."""


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def dependency_versions() -> dict[str, str | None]:
    """Python and the versions of ``DEPENDENCIES`` (None where not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _staging_prefix(out: Path) -> str:
    return f".{out.name}.staging-"


def _old_prefix(out: Path) -> str:
    return f".{out.name}.old-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def recover(out: Path) -> None:
    """Put back a set that the two-rename fallback left aside (killed between renames),
    and remove staging folders of processes that no longer run."""
    parent = out.parent
    if not parent.is_dir():
        return
    for p in parent.iterdir():
        name = p.name
        for prefix in (_staging_prefix(out), _old_prefix(out)):
            if not name.startswith(prefix):
                continue
            try:
                pid = int(name[len(prefix) :].split("-")[0])
            except ValueError:
                continue
            if _alive(pid) and pid != os.getpid():
                continue
            if prefix == _old_prefix(out) and not out.exists():
                os.rename(p, out)
            else:
                shutil.rmtree(p, ignore_errors=True)


def check_writable(out: Path) -> None:
    """``out`` may be (re)written: absent, an empty folder or an isocert result set.

    Raises:
        OutputError: it is a file, a folder of other files, or its parent is not writable.
    """
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise OutputError(
                f"--out {out}: exists and is not a folder; give a folder path (it is created)"
            )
        entries = [p for p in out.iterdir()]
        if entries and not (out / MANIFEST).is_file():
            raise OutputError(
                f"--out {out}: the folder holds files that isocert did not write (no "
                f"{MANIFEST}); choose a new or empty folder: isocert replaces its output "
                "folder whole and will not delete files it does not own"
            )
    parent = out.parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out}: {probe} is not a writable folder")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically with renameat2(RENAME_EXCHANGE); False if unsupported."""
    libc_name = ctypes.util.find_library("c")
    if libc_name is None:
        return False
    libc = ctypes.CDLL(libc_name, use_errno=True)
    fn = getattr(libc, "renameat2", None)
    if fn is None:
        return False
    at_fdcwd = -100
    rc = fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE)
    return bool(rc == 0)


def _swap_in(staging: Path, out: Path) -> None:
    if not out.exists():
        os.rename(staging, out)
        return
    if _exchange(staging, out):
        shutil.rmtree(staging, ignore_errors=True)  # now holds the old set
        return
    old = out.parent / f"{_old_prefix(out)}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    os.rename(out, old)
    os.rename(staging, out)
    shutil.rmtree(old, ignore_errors=True)


def _link_tree(src: Path, dst: Path) -> None:
    for p in src.rglob("*"):
        rel = p.relative_to(src)
        target = dst / rel
        if p.is_dir() and not p.is_symlink():
            target.mkdir(parents=True, exist_ok=True)
        elif p.is_file() and not p.is_symlink():
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(p, target)
            except OSError:
                shutil.copy2(p, target)


@contextmanager
def staged(out: Path, *, keep: bool = False) -> Iterator[Path]:
    """A staging folder for a new result set of ``out``, swapped in whole on success and
    removed on any error (the old set stays). ``keep`` starts it as a copy of the current
    set (hard links), for commands that add files to it.

    Raises:
        OutputError: ``out`` cannot be written (``check_writable``).
    """
    recover(out)
    check_writable(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f"{_staging_prefix(out)}{os.getpid()}-{uuid.uuid4().hex[:8]}"
    staging.mkdir()
    try:
        if keep and out.is_dir():
            _link_tree(out, staging)
        yield staging
        _swap_in(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise


def input_record(path: Path) -> dict[str, str]:
    """An input file's path and SHA-256 (for the manifest)."""
    return {"path": str(path), "sha256": sha256_file(path)}


def write_manifest(
    folder: Path,
    *,
    command: str,
    inputs: Mapping[str, Any],
    previous: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``manifest.json``: every file of ``folder`` with its SHA-256, this run's id,
    command and versions, and the inputs. ``previous`` (the manifest of the set a command
    added to) is kept under ``history``."""
    files = {
        str(p.relative_to(folder)): sha256_file(p)
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != MANIFEST and not p.name.startswith(".tmp-")
    }
    data = {
        "manifest_version": MANIFEST_VERSION,
        "run_id": uuid.uuid4().hex,
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": command,
        "isocert_version": __version__,
        "versions": dependency_versions(),
        "inputs": dict(inputs),
        "files": files,
        "history": [],
    }
    if previous:
        earlier = {k: previous[k] for k in ("run_id", "created", "command") if k in previous}
        data["history"] = [*previous.get("history", []), earlier]
    return atomic_write(folder / MANIFEST, json.dumps(data, indent=2, allow_nan=False) + "\n")


def read_manifest(folder: Path) -> dict[str, Any] | None:
    path = folder / MANIFEST
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise OutputError(f"{path}: unreadable manifest ({exc}); re-run the command") from None
    if not isinstance(data, dict) or not isinstance(data.get("files"), dict):
        raise OutputError(f"{path}: not an isocert manifest (no 'files'); re-run the command")
    return data


#: Files a report re-render replaces; they may differ from the manifest's hashes.
RENDERED = ("report.html", "report.pdf", "junit.xml")


def verify(folder: Path, *, allow_rendered: bool = True) -> dict[str, Any]:
    """Check ``folder`` against its manifest: every listed file present with its SHA-256,
    no file that is not listed. Returns the manifest.

    Raises:
        OutputError: no manifest, or a file missing, changed or added since it was written.
    """
    manifest = read_manifest(folder)
    if manifest is None:
        raise OutputError(
            f"{folder}: no {MANIFEST}, so nothing says these files belong together; re-run "
            "`isocert simulate` (or analyze) into a new folder"
        )
    listed: dict[str, str] = manifest["files"]
    problems = []
    for rel, digest in listed.items():
        p = folder / rel
        if not p.is_file():
            if not (allow_rendered and rel in RENDERED):
                problems.append(f"{rel} is missing")
        elif sha256_file(p) != digest and not (allow_rendered and rel in RENDERED):
            problems.append(f"{rel} was changed")
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        unlisted = p.is_file() and p.name != MANIFEST and rel not in listed
        if unlisted and not (allow_rendered and rel in RENDERED):
            problems.append(f"{rel} is not part of the set")
    if problems:
        shown = "; ".join(problems[:6]) + (
            f" and {len(problems) - 6} more" if len(problems) > 6 else ""
        )
        raise OutputError(
            f"{folder}: does not match its {MANIFEST} ({shown}): the folder was modified "
            "after isocert wrote it; re-run the command into a new folder"
        )
    return manifest
