"""The on-disk covering store: a 0-byte, truncated or foreign file is rebuilt, never an error.

Before: ``np.load`` raised EOFError on an empty file, which click turned into "Aborted!" and
exit code 1, and zipfile.BadZipFile on a half-written one (a traceback).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from isocert.cli import app
from isocert.safety.covering import CoveringCache
from isocert.safety.safeset import make_safe_set

N = 8


def _stored(tmp_path: Path) -> tuple[Path, bytes]:
    cache = CoveringCache(N, directory=tmp_path)
    cache.scaled(make_safe_set(0.3, 1.5, 30.0))
    assert cache.builds == 1
    (file,) = tmp_path.rglob("*.npz")
    return file, file.read_bytes()


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda good: b"", id="empty"),
        pytest.param(lambda good: good[: len(good) // 2], id="half_written"),
        pytest.param(lambda good: good[:30], id="header_only"),
        pytest.param(lambda good: b"PK\x03\x04" + b"\x00" * 200, id="bad_zip"),
        pytest.param(lambda good: b"\x93NUMPY" + b"\xff" * 100, id="bad_npy"),
        pytest.param(lambda good: b"not a covering at all\n" * 10, id="text"),
    ],
)
def test_damaged_store_file_is_rebuilt(damage: object, tmp_path: Path) -> None:
    file, good = _stored(tmp_path)
    file.write_bytes(damage(good))  # type: ignore[operator]
    cache = CoveringCache(N, directory=tmp_path)
    cov = cache.scaled(make_safe_set(0.3, 1.5, 30.0))
    assert (cache.builds, cache.loaded) == (1, 0)
    assert cov.n == N
    again = CoveringCache(N, directory=tmp_path)  # the rebuilt file is good again
    again.scaled(make_safe_set(0.3, 1.5, 30.0))
    assert (again.builds, again.loaded) == (0, 1)


def test_store_path_that_is_a_folder_is_rebuilt(tmp_path: Path) -> None:
    file, _ = _stored(tmp_path)
    file.unlink()
    file.mkdir()
    cache = CoveringCache(N, directory=tmp_path)
    cache.scaled(make_safe_set(0.3, 1.5, 30.0))
    assert (cache.builds, cache.loaded) == (1, 0)


def test_analyze_with_an_empty_store_file_is_not_aborted(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The whole command: every stored covering emptied, then `isocert analyze` runs."""
    store = tmp_path / "store"
    monkeypatch.setenv("ISOCERT_CACHE_DIR", str(store))
    cell = Path(__file__).resolve().parents[1] / "cells" / "ur5_paper.yaml"
    first = CliRunner().invoke(app, ["analyze", str(cell), "--out", str(tmp_path / "a")])
    assert first.exit_code == 0, first.output
    files = list(store.rglob("*.npz"))
    assert files
    for f in files:
        f.write_bytes(b"")
    second = CliRunner().invoke(app, ["analyze", str(cell), "--out", str(tmp_path / "b")])
    assert second.exit_code == 0, second.output
    assert "Aborted" not in second.output
    assert all(f.stat().st_size > 0 for f in files)
