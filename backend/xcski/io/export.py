"""Write any recording as CSV with unit-bearing headers (``time [s]``, ``LKneeAngles.x [rad]``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xcski.io._text import write_table
from xcski.io.recording import C3DRecording, Recording


def export_csv(recording: Recording, path: str | Path, *, part: str = "main") -> None:
    """CSV of ``time`` plus every channel; ``part="analog"`` writes a c3d's analog block instead.

    NaN (occluded markers) is written as an empty cell, which every reader here treats as NaN.
    """
    if part == "analog":
        if not isinstance(recording, C3DRecording):
            raise ValueError("part='analog' exists only for c3d recordings")
        names = ["time [s]"] + [
            f"{c} [{u}]" for c, u in zip(recording.analog_channels, recording.analog_units, strict=True)
        ]
        data = np.column_stack([recording.analog_time, recording.analog])
    elif part == "main":
        names = ["time [s]"] + [
            f"{c} [{u}]" for c, u in zip(recording.channels, recording.units, strict=True)
        ]
        data = np.column_stack([recording.time, recording.data])
    else:
        raise ValueError(f"part must be 'main' or 'analog', not {part!r}")
    names = [n.replace(",", ";") for n in names]  # a comma in a label would shift every column
    write_table(Path(path), [",".join(names)], data, delimiter=",")
