"""Files that depend on the cell alone, written by a forked process while the command runs on.

``isocert simulate`` writes analysis.json and the cell's figures (Figs. 1, 3, 4 of the
pairs it shows, ``robot_spheres.png``) beside the runs' results. They need nothing of the
runs: with the figure store warm they take ~0.25 s (PyBullet renders the robot's spheres),
with it cold seconds (matplotlib). Written in the parent they sit on the command's serial
path; here a forked child writes them into a private temporary folder while the parent
samples the human motion on the other core, and ``into`` moves them into the staging folder.

Fail closed and the same files either way: if the child fails, dies or cannot start, the
parent writes them itself into the staging folder; the temporary folder is removed in every
case (``stop``). Only where ``fork`` exists (Linux); elsewhere ``start`` returns a writer
that writes at ``into``.
"""

from __future__ import annotations

import multiprocessing
import os
import shutil
import signal
import tempfile
from collections.abc import Callable
from multiprocessing.connection import Connection
from multiprocessing.process import BaseProcess
from pathlib import Path

Write = Callable[[Path], list[Path]]


class BackgroundFiles:
    """``write(folder) -> files written`` run ahead in a forked child (see the module)."""

    def __init__(
        self,
        write: Write,
        process: BaseProcess | None,
        conn: Connection | None,
        folder: Path | None,
    ) -> None:
        self.write, self.process, self.conn, self.folder = write, process, conn, folder

    @classmethod
    def start(cls, write: Write) -> BackgroundFiles:
        if "fork" not in multiprocessing.get_all_start_methods():
            return cls(write, None, None, None)
        folder = Path(tempfile.mkdtemp(prefix="isocert-files-"))
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=_child, args=(write, folder, send), daemon=True)
        try:
            process.start()
        except OSError:
            send.close()
            receive.close()
            shutil.rmtree(folder, ignore_errors=True)
            return cls(write, None, None, None)
        send.close()
        return cls(write, process, receive, folder)

    def into(self, stage: Path) -> list[Path]:
        """The files in ``stage`` (moved from the child's folder, or written here)."""
        try:
            names = self._wait()
            if names is None:
                return self.write(stage)
            assert self.folder is not None
            moved = []
            for name in names:
                target = stage / name
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(str(self.folder / name), str(target))
                moved.append(target)
            return moved
        finally:
            self.stop()

    def stop(self) -> None:
        """End the child (if still running) and remove its folder."""
        if self.process is not None:
            if self.process.is_alive():
                self.process.kill()
            self.process.join()
            self.process = None
        if self.conn is not None:
            self.conn.close()
            self.conn = None
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder = None

    def _wait(self) -> list[str] | None:
        """The child's files (relative names), or None: it failed, died or never started."""
        if self.conn is None or self.folder is None:
            return None
        try:
            names = self.conn.recv()
        except (EOFError, OSError):
            return None
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            return None
        root = self.folder.resolve()
        for n in names:  # only files inside its own folder
            path = (self.folder / n).resolve()
            if not path.is_file() or root not in path.parents:
                return None
        return names


def _child(write: Write, folder: Path, send: Connection) -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C ends it at once, silently
    names: list[str] | None = None
    try:
        names = [str(p.relative_to(folder)) for p in write(folder)]
    except BaseException:  # the parent writes them itself
        names = None
    finally:
        try:
            send.send(names)
        finally:
            send.close()
            os._exit(0)  # no atexit handler of the parent runs here
