"""Configuration from environment variables (documented in README.md, "Configuration")."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Settings:
    data_dir: Path
    database_url: str
    host: str
    port: int
    max_upload_mb: int
    workers: int
    dask_scheduler: str | None
    session_hours: float
    login_max_failures: int
    login_window_s: float
    web_workers: int = 1
    request_threads: int = 4

    @property
    def uploads_dir(self) -> Path:
        return self.data_dir / "uploads"

    @property
    def results_dir(self) -> Path:
        return self.data_dir / "results"

    @property
    def tmp_dir(self) -> Path:
        return self.data_dir / "tmp"

    @property
    def max_upload_bytes(self) -> int:
        return self.max_upload_mb * 1024 * 1024

    def ensure_dirs(self) -> None:
        for d in (self.data_dir, self.uploads_dir, self.results_dir, self.tmp_dir):
            d.mkdir(parents=True, exist_ok=True)


def _number(name: str, default: T, parse: Callable[[str], T], what: str) -> T:
    """Every variable is read the same way: unset or empty means the default; a value that does not
    parse stops the program with a message naming the variable (not a bare ValueError traceback)."""
    raw = os.environ.get(name, "").strip()
    if raw == "":
        return default
    try:
        return parse(raw)
    except ValueError:
        raise SystemExit(f"{name}={raw!r} is not {what}") from None


def _int(name: str, default: int) -> int:
    return _number(name, default, int, "an integer")


def _float(name: str, default: float) -> float:
    return _number(name, default, _finite, "a number")


def _finite(raw: str) -> float:
    value = float(raw)
    if not math.isfinite(value):
        raise ValueError(raw)
    return value


def _text(name: str, default: str) -> str:
    return os.environ.get(name, "").strip() or default


def load_settings() -> Settings:
    data_dir = Path(_text("XCSKI_DATA_DIR", "./data")).resolve()
    url = _text("XCSKI_DATABASE_URL", f"sqlite:///{data_dir / 'xcski.db'}")
    # One core stays free for the web server itself (issue 2: workers = cores − 1, at least 1).
    default_workers = max(1, (os.cpu_count() or 2) - 1)
    return Settings(
        data_dir=data_dir,
        database_url=url,
        host=_text("XCSKI_HOST", "127.0.0.1"),
        port=_int("XCSKI_PORT", 8000),
        max_upload_mb=_int("XCSKI_MAX_UPLOAD_MB", 512),
        workers=_int("XCSKI_WORKERS", default_workers),
        dask_scheduler=_text("XCSKI_DASK_SCHEDULER", "") or None,
        session_hours=_float("XCSKI_SESSION_HOURS", 12.0),
        login_max_failures=_int("XCSKI_LOGIN_MAX_FAILURES", 5),
        login_window_s=_float("XCSKI_LOGIN_WINDOW_S", 300.0),
        # Web server processes: more than one uses more cores for requests (one of them dispatches
        # jobs, see jobs.dispatcher.SingleDispatcher); answer caches are per process, auth changes
        # reach every process at once (store.accounts.share_principal_changes). Two by default where there are
        # two cores: 50 clients on 2 cores, p99 96 ms instead of 160 ms (benchmarks/api_load.py).
        web_workers=max(1, _int("XCSKI_WEB_WORKERS", min(2, os.cpu_count() or 1))),
        # Threads per web process for sync handlers (see api.app for why few).
        request_threads=max(1, _int("XCSKI_REQUEST_THREADS", 4)),
    )
