"""Re-read an input recording inside a job exactly as it was read at upload (same kind and options)."""

from __future__ import annotations

from typing import Any

from xcski import io as readers
from xcski.jobs.context import JobError, TrialInput
from xcski.store.recordings import IMPORT_OPTIONS_KEY


def load_recording(trial: TrialInput) -> Any:
    options = dict(trial.meta.get(IMPORT_OPTIONS_KEY) or {})
    try:
        return readers.load(trial.path, kind=trial.kind, **options)
    except FileNotFoundError as exc:
        raise JobError(f"the stored file of {trial.original_name} is missing; upload it again") from exc
    except readers.ReadError as exc:
        # The message names the storage path; the coach knows the file by its own name.
        detail = str(exc).replace(str(trial.path), trial.original_name)
        raise JobError(f"{trial.original_name} could not be read again: {detail}") from exc
