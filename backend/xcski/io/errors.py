"""Errors raised by the readers.

Every reader failure is a :class:`ReadError` whose message names the file and the place where
reading stopped (byte offset, line, frame or channel), so the upload API can answer 422 with
``str(error)`` and a coach can see what to fix.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class ReadError(ValueError):
    """A file could not be read as the requested (or detected) kind.

    ``where`` is a short location such as ``"byte 512"``, ``"line 17"``, ``"frame 40"`` or
    ``"channel left_fz"``; ``None`` when the problem concerns the whole file (e.g. its size).
    """

    def __init__(self, path: str | Path | None, message: str, where: str | None = None) -> None:
        self.path = str(path) if path is not None else "<input>"
        self.where = where
        self.reason = message
        location = f" ({where})" if where else ""
        super().__init__(f"{self.path}{location}: {message}")


class UnknownFormatError(ReadError):
    """Content matches none of the accepted formats."""


class CorruptFileError(ReadError):
    """The file claims a format but its structure is broken (truncated, wrong magic, lying header)."""


class LimitExceededError(ReadError):
    """The file exceeds a safety limit (size, frame count, column count, absurd rate)."""


class UnitError(ReadError):
    """A unit is missing, unknown, or contradicts the data."""


class TimestampError(ReadError):
    """Timestamps are not strictly increasing (duplicated or going back in time)."""


class DataError(ReadError):
    """Values are unusable: non-numeric cells, a channel with only NaN, a missing column."""


class OptionsNeededError(UnitError, DataError):
    """The file is readable once some options are given: ``options`` lists every one at once.

    Each item is ``{"option", "why", "choices", "guess", "guess_basis"}``; ``guess`` is None where the
    data allow no safe guess, else a value the coach should confirm (``guess_basis`` says why).
    """

    def __init__(
        self, path: str | Path | None, message: str, where: str | None, options: list[dict[str, Any]]
    ) -> None:
        super().__init__(path, message, where)
        self.options = options
