"""isocert.report.background: the cell's files written ahead in a forked child."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from isocert.report.background import BackgroundFiles

PARENT = os.getpid()


def _write(folder: Path) -> list[Path]:
    (folder / "pairs" / "a").mkdir(parents=True, exist_ok=True)
    files = [folder / "analysis.json", folder / "pairs" / "a" / "fig.png"]
    files[0].write_text(f'{{"by": "{"child" if os.getpid() != PARENT else "parent"}"}}')
    files[1].write_bytes(b"\x89PNG")
    return files


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_written_by_the_child_and_moved_into_the_stage(tmp_path: Path) -> None:
    ahead = BackgroundFiles.start(_write)
    temp = ahead.folder
    assert temp is not None and ahead.process is not None
    files = ahead.into(tmp_path)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in files) == [
        "analysis.json",
        "pairs/a/fig.png",
    ]
    assert _contents(tmp_path)["analysis.json"] == b'{"by": "child"}'
    assert not temp.exists()  # its temporary folder is gone


@pytest.mark.parametrize("how", ["raises", "dies", "escapes", "missing"])
def test_a_failed_child_means_the_parent_writes(tmp_path: Path, how: str) -> None:
    def write(folder: Path) -> list[Path]:
        if os.getpid() == PARENT:
            return _write(folder)
        if how == "raises":
            raise RuntimeError("no")
        if how == "dies":
            os._exit(3)
        if how == "escapes":  # a name outside its own folder is never moved
            (folder.parent / "outside.txt").write_text("x")
            return [folder / ".." / "outside.txt"]
        return [folder / "never-written.json"]

    ahead = BackgroundFiles.start(write)
    temp = ahead.folder
    ahead.into(tmp_path)
    (Path(tempfile.gettempdir()) / "outside.txt").unlink(missing_ok=True)
    assert _contents(tmp_path)["analysis.json"] == b'{"by": "parent"}'
    assert temp is not None and not temp.exists()


def test_stop_before_into_ends_the_child_and_cleans_up() -> None:
    def slow(folder: Path) -> list[Path]:
        import time

        time.sleep(30)
        return _write(folder)

    ahead = BackgroundFiles.start(slow)
    temp, proc = ahead.folder, ahead.process
    ahead.stop()
    assert temp is not None and not temp.exists()
    assert proc is not None and not proc.is_alive()
    ahead.stop()  # twice is harmless
