"""Ctrl-C: an interrupted command exits 130 with one line on stderr, never a verdict's code.

A CI pipeline reads exit code 1 as FAIL; an interrupted run has no verdict, so it must not
exit 1 (click's "Aborted!") nor 0. 130 is the shell's code for a process ended by SIGINT
(128 + 2). The line says what the output folder holds now, read from the folder itself: the
staged writing of :mod:`isocert.evidence.outputs` swaps a new result set in whole or not at
all, so the folder holds the set it held before (left as it was) or, when the interrupt came
after the swap, this run's complete set.

Some libraries swallow the KeyboardInterrupt that Python raises on SIGINT (numba's compiler
runs in a ctypes callback, where an exception is "ignored" and printed), and a process pool
turns it into a broken pool: so the command also watches for SIGINT itself (:func:`watch`),
and a command during which SIGINT arrived ends with 130 however it ended otherwise.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

#: Exit code of an interrupted command (128 + SIGINT): not PASS, FAIL, bad input or INCOMPLETE.
EXIT_INTERRUPTED = 130

#: The output folders this process began to replace, with the run id (manifest.json) of the
#: set each held before (None: no set).
_REPLACING: dict[Path, str | None] = {}


def run_id(folder: Path) -> str | None:
    """The run id of the result set in ``folder`` (None: no readable manifest)."""
    from isocert.errors import IsocertError
    from isocert.evidence.outputs import read_manifest

    try:
        manifest = read_manifest(folder) if folder.is_dir() else None
    except IsocertError:
        return None
    found = None if manifest is None else manifest.get("run_id")
    return found if isinstance(found, str) else None


def reset() -> None:
    """Forget the folders of an earlier command run in this process (a new command starts)."""
    _REPLACING.clear()


def replacing(out: Path) -> None:
    """Note that this process is about to stage a new set for ``out`` (before it starts)."""
    _REPLACING.setdefault(out, run_id(out))


def message(*, ran_on: bool = False) -> str:
    """The line printed on an interrupt: no verdict, exit 130, and what each output folder
    this process began to replace holds now. A set that the two-rename fallback left aside
    is put back first, and this process's staging folders are removed (``recover``).
    ``ran_on``: SIGINT arrived but was swallowed by a library and the command ran to its end.
    """
    from isocert.evidence.outputs import recover

    head = "interrupted: the command was stopped before it finished; no verdict (exit code 130)"
    if ran_on:
        head = (
            "interrupted: Ctrl-C arrived while the command ran (a library swallowed it, so it "
            "ran on to its end); the exit code is 130, not its verdict's"
        )
    if not _REPLACING:
        return f"{head}; the output folder was left as it was (nothing was written)"
    parts = []
    for out, before in _REPLACING.items():
        with contextlib.suppress(OSError):  # a folder removed meanwhile: say what is there
            recover(out)
        now = run_id(out)
        if now == before:
            state = "left as it was" if before is not None or out.exists() else "not created"
            parts.append(f"{out} was {state}")
        else:
            parts.append(f"{out} holds this run's complete result set (written before the stop)")
    return f"{head}; {'; '.join(parts)}"


@contextlib.contextmanager
def ignoring_sigint() -> Iterator[None]:
    """SIGINT ignored inside the block (main thread only), the previous handler restored."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@dataclass
class Watch:
    """Whether SIGINT arrived inside :func:`watch` (mutable: set by the signal handler)."""

    seen: bool = False


@contextlib.contextmanager
def watch() -> Iterator[Watch]:
    """Note every SIGINT inside the block, then raise KeyboardInterrupt as Python does (or
    call the handler that was installed). Nothing is installed off the main thread or where
    SIGINT is ignored (a background job keeps ignoring it)."""
    state = Watch()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN or previous is None:
        yield state
        return

    def on_sigint(signum: int, frame: FrameType | None) -> None:
        state.seen = True
        if callable(previous):
            previous(signum, frame)
        else:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)
