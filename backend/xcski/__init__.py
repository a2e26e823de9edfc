"""XC Ski Lab: cross-country skiing analysis (simulation, DTW baselines, pole IMU)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> None:
    """Point numba's on-disk cache (``cache=True``) at a folder named by the engines' sources.

    numba checks a cached kernel against the one source file that defines it, not against the files
    whose functions it compiled in: after a change to ``engines/simulation/dynamics.py`` the cached
    integrator of ``integrator.py`` kept running the old right-hand side (seen while tuning #19).
    A folder per version of all engine sources (their SHA-256) can never serve a stale kernel; a
    fresh version compiles once, as a fresh checkout does. Set before numba is imported (it reads
    the variable then); an explicit ``NUMBA_CACHE_DIR`` wins."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "xcski" / "numba"
    os.environ["NUMBA_CACHE_DIR"] = str(base / sources_digest(Path(__file__).resolve().parent / "engines"))


def sources_digest(folder: Path) -> str:
    """16 hex digits of the SHA-256 over every ``.py`` file under ``folder`` (names and bytes)."""
    digest = hashlib.sha256()
    for source in sorted(folder.rglob("*.py")):
        digest.update(source.relative_to(folder).as_posix().encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


_numba_cache_dir()
