"""Running an importer for the API: the upload, the preview and the re-import read a file the same way
and answer a refusal the same way (422 naming the coach's file, never the server path)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from xcski import io as readers
from xcski.api.errors import ApiError, read_error_answer
from xcski.store.recordings import IMPORT_OPTIONS_KEY


def load_for_api(path: str | Path, kind: str | None, options: dict[str, Any], filename: str) -> Any:
    """The recording, or ApiError 422: the importer's message with ``filename`` for the stored path,
    or "unsupported import option" for an option the importer does not take."""
    try:
        return readers.load(path, kind=kind, **options)
    except readers.ReadError as exc:
        raise read_error_answer(exc, str(path), filename) from exc
    except TypeError as exc:  # an option the importer does not take
        raise ApiError(422, f"{filename}: unsupported import option ({exc})", code="invalid_option") from exc


def stored_meta(recording: Any, options: dict[str, Any]) -> dict[str, Any]:
    """Trial.meta of a recording: its summary, and the options it was read with (jobs re-read the
    file with the same units, rate and calibration)."""
    meta: dict[str, Any] = recording.summary()
    if options:
        meta[IMPORT_OPTIONS_KEY] = options
    return meta
