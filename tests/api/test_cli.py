"""The console script: migrate, create-coach, selftest through the real queue and process pool."""

from __future__ import annotations

import json
import subprocess

from xcski.store import migrate

from ..support import XCSKI, server_env


def _run(args: list[str], env: dict[str, str], timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*XCSKI, *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_migrate_create_coach_and_selftest(tmp_path) -> None:
    env = server_env(tmp_path / "data", XCSKI_WORKERS="1")
    r = _run(["migrate"], env)
    head = migrate.head_revision(f"sqlite:///{tmp_path / 'data' / 'xcski.db'}")
    assert r.returncode == 0 and f"database at revision {head}" in r.stdout, r.stderr
    assert (tmp_path / "data" / "xcski.db").is_file()
    r = _run(["create-coach", "new@example.org", "--role", "viewer", "--password", "long enough"], env)
    assert r.returncode == 0 and "viewer new@example.org" in r.stdout, r.stderr
    r = _run(["create-coach", "short@example.org", "--password", "short"], env)
    assert r.returncode == 2 and "10 characters" in r.stderr
    r = _run(["selftest", "--steps", "4", "--seconds", "0.5"], env)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout[r.stdout.index("{") :])
    assert summary["status"] == "succeeded" and summary["result"]["max_error"] < 1e-4
    r = _run(["--help"], env)
    assert r.returncode == 0 and "serve" in r.stdout
