"""Pole IMU engine (thesis ch. 5): filtering, orientation, three-tap sync, contact events, validation.

Public API (stable; scripts, team tools and checks call it):

- :func:`estimate_orientation` — roll/pitch of the pole (``method="pole" | "mcginnis" | "vqf"``)
- :func:`detect_contacts` — pole plant and lift (``"pendulum" | "velocity_ratio" | "fasel" | "myklebust"``)
- :func:`analyze` — the whole pipeline → :class:`PoleAnalysis` (``to_arrays()`` for npz, ``summary()`` JSON)
- :func:`pair_poles` — left and right pole: timing offset, pattern (DP/V2, V1, diagonal), symmetry indices
- :func:`plant_forces` — impulse, mean and peak force and power per plant (a force handle; force.py)
- building blocks: :func:`calibrate`, :func:`lowpass`, :func:`debounce_button`, :func:`imu_taps`,
  :func:`button_taps`, :func:`fit_clock`, :func:`validate_events`, :func:`cycle_table`,
  :func:`propulsive_force`, :func:`pendulum_acceleration`; synthetic sessions in :mod:`.synthetic`.
"""

from .bilateral import Bilateral, pair_poles, symmetry_index
from .button import ButtonEvents, debounce_button
from .contacts import CONTACT_METHODS, Contacts, detect_contacts
from .cycles import CYCLE_COLUMNS, CycleTable, cycle_table, propulsive_force
from .filtering import Calibration, calibrate, detect_rest, lowpass
from .force import PlantForces, force_taps, plant_forces, xcorr_offset
from .orientation import METHODS as ORIENTATION_METHODS
from .orientation import Orientation, estimate_orientation
from .pendulum import pendulum_acceleration, tip_residual
from .pipeline import PoleAnalysis, analyze
from .sync import ClockFit, SyncError, button_taps, fit_clock, imu_taps, manual_clock, resample
from .validation import EventAgreement, Validation, agreement, match_events, validate_events

__all__ = [
    "CONTACT_METHODS",
    "CYCLE_COLUMNS",
    "ORIENTATION_METHODS",
    "Bilateral",
    "ButtonEvents",
    "Calibration",
    "ClockFit",
    "Contacts",
    "CycleTable",
    "EventAgreement",
    "Orientation",
    "PlantForces",
    "PoleAnalysis",
    "SyncError",
    "Validation",
    "agreement",
    "analyze",
    "button_taps",
    "calibrate",
    "cycle_table",
    "debounce_button",
    "detect_contacts",
    "detect_rest",
    "estimate_orientation",
    "fit_clock",
    "force_taps",
    "imu_taps",
    "lowpass",
    "manual_clock",
    "match_events",
    "pair_poles",
    "pendulum_acceleration",
    "plant_forces",
    "propulsive_force",
    "resample",
    "symmetry_index",
    "tip_residual",
    "validate_events",
    "xcorr_offset",
]
