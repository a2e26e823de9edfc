"""Simulation engine: augmented-Lagrangian multibody core and the two skate-skier models (thesis ch. 2–3).

Public API: :func:`simulate`, :class:`SimulationResult`, :func:`what_if`, :func:`sweep`,
:func:`synthetic_session`, :class:`Measurements`.
"""

from xcski.engines.simulation.api import build_setup, simulate
from xcski.engines.simulation.engine import SimulationError, joint_reactions
from xcski.engines.simulation.measurements import Measurements, leg_euler_angles, segment_strokes
from xcski.engines.simulation.result import SimulationResult

__all__ = [
    "Measurements",
    "SimulationError",
    "SimulationResult",
    "build_setup",
    "joint_reactions",
    "leg_euler_angles",
    "segment_strokes",
    "simulate",
]
