"""What a job function sees: its parameters, its input trials as files, and a progress reporter."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from sqlalchemy.orm import Session


class JobError(Exception):
    """A failure explained in a coach's words; ``detail`` keeps the technical part for the job log."""

    def __init__(self, message: str, detail: str = "") -> None:
        super().__init__(message)
        self.message = message
        self.detail = detail


class JobCancelled(Exception):
    pass


@dataclass(frozen=True)
class TrialInput:
    id: int
    kind: str
    original_name: str
    path: Path
    meta: dict[str, Any]
    session_id: int
    session_date: str
    athlete_id: int


@dataclass(frozen=True)
class AthleteInput:
    """The athlete whose recordings a job reads, as the job needs it (SI units)."""

    id: int
    height_m: float | None
    mass_kg: float | None
    sex: str | None = None  # "male" | "female" | "other" | None, as the athlete record says


@dataclass
class JobOutput:
    """Summary (JSON, stored in the job row) and arrays (stored as the job's .npz artifact).

    ``store`` runs inside the transaction that marks the job succeeded, so rows it writes (a Baseline,
    Comparisons) appear together with the result or not at all.
    """

    summary: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    store: Callable[[Session, int], None] | None = None


@dataclass
class JobContext:
    job_id: int
    team_id: int
    params: dict[str, Any]
    trials: list[TrialInput]
    report: Callable[[float, str], None]
    log_lines: list[str] = field(default_factory=list)
    # set by the runner: a logged line goes to the job's log at once, with its time (live log)
    note: Callable[[str], None] | None = None
    data_dir: Path = Path(".")
    database_url: str = ""  # for kinds that read stored results (a baseline) — never for engines
    # The athlete of the first input recording, handed over so a kind needs no database for it.
    athlete: AthleteInput | None = None

    def progress(self, fraction: float, stage: str) -> None:
        """Report progress (0–1) and stage text; raises JobCancelled when a cancel was asked for."""
        self.report(min(1.0, max(0.0, float(fraction))), stage)

    def log(self, line: str) -> None:
        """A line for the scientist's technical log (what the engine found, rejected, assumed)."""
        if self.note is not None:
            self.note(line)
        else:
            self.log_lines.append(line)

    def trials_of_kind(self, *kinds: str) -> list[TrialInput]:
        return [t for t in self.trials if t.kind in kinds]
