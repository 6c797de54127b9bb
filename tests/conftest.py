"""Shared test fixtures: paths to the repo, to the excerpts and reference copies in
``tests/data``, and to the read-only ../shared folder.

Unit tests run without ../shared: they read the licensed excerpts of the recorded takes in
``tests/data/human_motion`` (``motion_dir``) and the reference values copied, with their
source, in ``tests/data/reference`` (``reference_dir``). Only tests marked
``@pytest.mark.suite`` may read ../shared (``shared_dir``); they fail with a clear message,
never skip, when it is missing. ``pytest -m "not suite"`` runs the unit tests alone.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CELLS = REPO / "cells"
DATA = REPO / "tests" / "data"
MOTION = DATA / "human_motion"
REFERENCE = DATA / "reference"

SUITE = "suite"


def missing_shared_message(what: str) -> str:
    return (
        f"{what} needs ../shared (the full recorded takes and reference notes), not found at "
        f'{SHARED}; run the unit tests alone with `pytest -m "not suite"`'
    )


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Only suite tests may read ../shared, and a suite test fails (never skips) without it."""
    suite = item.get_closest_marker(SUITE) is not None
    if not suite and "shared_dir" in getattr(item, "fixturenames", ()):
        pytest.fail(
            f"{item.nodeid} reads ../shared but is not marked @pytest.mark.suite; unit tests "
            "read tests/data (motion_dir, reference_dir)",
            pytrace=False,
        )
    if suite and not SHARED.is_dir():
        pytest.fail(missing_shared_message(item.nodeid), pytrace=False)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """../shared, for tests marked ``suite`` only (``pytest_runtest_setup`` checks)."""
    if not SHARED.is_dir():
        pytest.fail(missing_shared_message("this test"), pytrace=False)
    return SHARED


@pytest.fixture(scope="session")
def motion_dir() -> Path:
    """Excerpts of the recorded takes (MIT licence, tests/data/human_motion/README.md)."""
    return MOTION


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """Reference values copied from ../shared/reference with their sources."""
    return REFERENCE


@pytest.fixture(scope="session")
def cells_dir() -> Path:
    return CELLS


@pytest.fixture(scope="session", autouse=True)
def isolated_covering_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """Every test builds and reads coverings in a fresh folder of this session, never in the
    user's ~/.cache/isocert: a warm user cache would hide a broken covering construction.
    (Set before any test runs, so subprocesses and workers inherit it.)"""
    path = tmp_path_factory.mktemp("covering-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ISOCERT_CACHE_DIR", str(path))
        yield path
