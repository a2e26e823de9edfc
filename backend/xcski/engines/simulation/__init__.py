"""Simulation engine: augmented-Lagrangian multibody core and the two skate-skier models (thesis ch. 2–3).

Public API: :func:`simulate`, :class:`SimulationResult`, :func:`what_if` (with :func:`what_if_context`),
:func:`full_rerun`, :func:`sweep`, :func:`steady_state`, :func:`synthetic_session`, :class:`Measurements`,
:func:`joint_reactions`, :func:`segment_strokes` / :func:`segment_strokes_from_markers`.
See docs/simulation.md.
"""

from xcski.engines.simulation.engine import SimulationError, joint_reactions
from xcski.engines.simulation.measurements import (
    Measurements,
    leg_euler_angles,
    segment_strokes,
    segment_strokes_from_markers,
)
from xcski.engines.simulation.pipeline import build_setup, simulate, sweep
from xcski.engines.simulation.reduced import (
    WHAT_IF_KEYS,
    WhatIfContext,
    full_rerun,
    what_if,
    what_if_context,
)
from xcski.engines.simulation.result import SimulationResult
from xcski.engines.simulation.steady import steady_state
from xcski.engines.simulation.synthetic import SyntheticSession, synthetic_session

__all__ = [
    "WHAT_IF_KEYS",
    "Measurements",
    "SimulationError",
    "SimulationResult",
    "SyntheticSession",
    "WhatIfContext",
    "build_setup",
    "full_rerun",
    "joint_reactions",
    "leg_euler_angles",
    "segment_strokes",
    "segment_strokes_from_markers",
    "simulate",
    "steady_state",
    "sweep",
    "synthetic_session",
    "what_if",
    "what_if_context",
]
