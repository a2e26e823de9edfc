"""Shared, cached simulation runs for the simulation-engine tests (each costs seconds)."""

from __future__ import annotations

import pytest
from xcski.engines.simulation import SimulationResult, simulate


@pytest.fixture(scope="session")
def model1_30() -> SimulationResult:
    return simulate(model=1, preset="thesis", strokes=30)


@pytest.fixture(scope="session")
def model2_30() -> SimulationResult:
    return simulate(model=2, preset="thesis", strokes=30)
