"""Every XCSKI_* variable is parsed the same way; a bad value stops start-up with a clear message."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from xcski.settings import load_settings


@pytest.mark.parametrize(
    ("name", "value", "what"),
    [
        ("XCSKI_SESSION_HOURS", "abc", "a number"),
        ("XCSKI_LOGIN_WINDOW_S", "nan", "a number"),
        ("XCSKI_PORT", "80.5", "an integer"),
        ("XCSKI_WORKERS", "two", "an integer"),
    ],
)
def test_a_bad_value_names_the_variable(monkeypatch, name: str, value: str, what: str) -> None:
    monkeypatch.setenv(name, value)
    with pytest.raises(SystemExit) as exc:
        load_settings()
    assert str(exc.value) == f"{name}={value!r} is not {what}"


def test_empty_means_the_default_for_every_kind_of_variable(monkeypatch, tmp_path) -> None:
    for name in (
        "XCSKI_SESSION_HOURS",
        "XCSKI_PORT",
        "XCSKI_HOST",
        "XCSKI_DASK_SCHEDULER",
    ):
        monkeypatch.setenv(name, "")
    monkeypatch.setenv("XCSKI_DATA_DIR", str(tmp_path))
    settings = load_settings()
    assert (settings.session_hours, settings.port, settings.host) == (
        12.0,
        8000,
        "127.0.0.1",
    )
    assert settings.dask_scheduler is None
    monkeypatch.setenv("XCSKI_SESSION_HOURS", " 1.5 ")
    assert load_settings().session_hours == 1.5


def test_the_command_line_exits_with_the_message_and_no_traceback(tmp_path) -> None:
    env = {
        "XCSKI_SESSION_HOURS": "abc",
        "XCSKI_DATA_DIR": str(tmp_path),
        "PATH": "/usr/bin:/bin",
    }
    code = "from xcski.settings import load_settings; load_settings()"
    env["PYTHONPATH"] = os.environ.get("PYTHONPATH", "")
    done = subprocess.run(
        [sys.executable, "-c", code],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    assert done.stderr.strip() == "XCSKI_SESSION_HOURS='abc' is not a number"
