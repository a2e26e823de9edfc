"""Pole IMU engine (thesis ch. 5): filtering, orientation, three-tap sync, contact events, validation.

Public API (stable; scripts, team tools and checks call it):

- :func:`estimate_orientation` — roll/pitch of the pole (``method="pole" | "mcginnis" | "vqf"``)
- :func:`detect_contacts` — pole plant and lift (``"pendulum" | "velocity_ratio" | "fasel" | "myklebust"``)
- :func:`analyze` — the whole pipeline → :class:`PoleAnalysis` (``to_arrays()`` for npz, ``summary()`` JSON)
- building blocks: :func:`calibrate`, :func:`lowpass`, :func:`debounce_button`, :func:`imu_taps`,
  :func:`button_taps`, :func:`fit_clock`, :func:`validate_events`, :func:`cycle_table`,
  :func:`propulsive_force`, :func:`pendulum_acceleration`; synthetic sessions in :mod:`.synthetic`.
"""

from .button import ButtonEvents, debounce_button
from .contacts import CONTACT_METHODS, Contacts, detect_contacts
from .cycles import CYCLE_COLUMNS, CycleTable, cycle_table, propulsive_force
from .filtering import Calibration, calibrate, detect_rest, lowpass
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
    "ButtonEvents",
    "Calibration",
    "ClockFit",
    "Contacts",
    "CycleTable",
    "EventAgreement",
    "Orientation",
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
    "imu_taps",
    "lowpass",
    "manual_clock",
    "match_events",
    "pendulum_acceleration",
    "propulsive_force",
    "resample",
    "tip_residual",
    "validate_events",
]
