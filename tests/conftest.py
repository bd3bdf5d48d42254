"""Shared fixtures. Data from ../shared/data is for tests only and is never copied here."""

import os
from pathlib import Path

import pytest

# VOXMOCAP_SHARED_DATA overrides the location (e.g. for a git worktree outside the project).
SHARED_DATA = Path(
    os.environ.get("VOXMOCAP_SHARED_DATA")
    or Path(__file__).resolve().parents[1].parent / "shared" / "data"
)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared data folder; tests that need it skip cleanly when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA
