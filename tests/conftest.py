"""Shared pytest fixtures: where the repo and the real external recordings live."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# ../shared sits beside the checkout (for developers and CI, never shipped to users).
SHARED = REPO.parent / "shared"
EXTERNAL = SHARED / "data" / "external"
THESIS = SHARED / "seed" / "thesis.txt"


@pytest.fixture(scope="session")
def external_dir() -> Path:
    """Folder of real third-party recordings (each subfolder has a SOURCE.md)."""
    if not EXTERNAL.is_dir():
        pytest.fail(f"real recordings expected at {EXTERNAL} (../shared beside the checkout)")
    return EXTERNAL
