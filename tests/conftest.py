"""Shared test fixtures: paths to the repo and to the read-only ../shared folder."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
CELLS = REPO / "cells"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.is_dir():
        pytest.fail(f"../shared not found at {SHARED}: tests read reference data from there")
    return SHARED


@pytest.fixture(scope="session")
def cells_dir() -> Path:
    return CELLS
