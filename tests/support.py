"""Test helpers that use the real parts: a real server process on a free port, real HTTP."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import psutil

REPO = Path(__file__).resolve().parents[1]
XCSKI = [sys.executable, "-m", "xcski.cli"]
ADMIN_EMAIL = "admin@example.org"
ADMIN_PASSWORD = "correct horse battery"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def server_env(data_dir: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        {
            "XCSKI_DATA_DIR": str(data_dir),
            "XCSKI_ADMIN_EMAIL": ADMIN_EMAIL,
            "XCSKI_ADMIN_PASSWORD": ADMIN_PASSWORD,
            "XCSKI_LOG_LEVEL": "WARNING",
        }
    )
    env.pop("XCSKI_DATABASE_URL", None)
    if os.environ.get("XCSKI_TEST_DATABASE_URL"):
        env["XCSKI_DATABASE_URL"] = os.environ["XCSKI_TEST_DATABASE_URL"]
    env.update(extra)
    return env


def reset_database(url: str) -> None:
    """A clean schema on the shared server database of a PostgreSQL run."""
    from sqlalchemy import text
    from xcski.store.db import get_engine

    engine = get_engine(url)
    with engine.begin() as conn:
        conn.execute(text("DROP SCHEMA public CASCADE"))
        conn.execute(text("CREATE SCHEMA public"))
    engine.dispose()


class LiveServer:
    """`xcski serve` as a child process (its own process group, so workers die with it).

    On a PostgreSQL run every server shares one database. A server on a data folder that does not
    exist yet starts from a clean schema, as it would from a fresh SQLite file (else the jobs and
    coaches of an earlier test module show up in this one's lists); a server started again on a
    folder (a restart, the demo loaded first) keeps what was stored, as SQLite would.
    """

    def __init__(self, data_dir: Path, **env: str) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        self.env = server_env(data_dir, XCSKI_PORT=str(self.port), **env)
        shared = os.environ.get("XCSKI_TEST_DATABASE_URL")
        if shared and self.env.get("XCSKI_DATABASE_URL") == shared and not data_dir.exists():
            reset_database(shared)
        self.proc: subprocess.Popen[bytes] | None = None
        self.log_path = data_dir / f"server-{self.port}.log"

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self, timeout: float = 180.0) -> LiveServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "ab")  # noqa: SIM115 - closed with the process
        self.proc = subprocess.Popen(
            [*XCSKI, "serve"], env=self.env, stdout=log, stderr=log, start_new_session=True
        )
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log_path.read_text()[-3000:]}")
            try:
                if httpx.get(self.url + "/api/v1/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"server did not start: {self.log_path.read_text()[-3000:]}")

    def kill(self) -> None:
        """Hard kill of the server and its worker processes (as a crash would)."""
        if self.proc and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()


@contextmanager
def live_server(data_dir: Path, **env: str) -> Iterator[LiveServer]:
    server = LiveServer(data_dir, **env).start()
    try:
        yield server
    finally:
        server.stop()


def login(
    client: httpx.Client | Any, email: str = ADMIN_EMAIL, password: str = ADMIN_PASSWORD
) -> dict[str, str]:
    r = client.post("/api/v1/auth/login", json={"email": email, "password": password})
    assert r.status_code == 200, r.text
    return {"Authorization": f"Bearer {r.json()['token']}"}


def wait_job(
    client: httpx.Client | Any,
    headers: dict[str, str],
    job_id: int,
    timeout: float = 120.0,
    until: tuple[str, ...] = ("succeeded", "failed", "cancelled"),
) -> dict[str, Any]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()
        if job["status"] in until:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} still {job['status']} after {timeout}s: {job}")


def job_pool_pids(data_dir: Path) -> list[int]:
    """Processes of the local job pool: children of the web process that dispatches jobs (the one
    named in ``dispatcher.lock``; with one web process, the server itself)."""
    holder = int((data_dir / "dispatcher.lock").read_text().strip().rsplit(":", 1)[1])
    return [
        p.pid
        for p in psutil.Process(holder).children()
        if "resource_tracker" not in " ".join(p.cmdline())
    ]


def job_row(database_url: str, job_id: int) -> Any:
    """The job's row as it is now in the database, detached from its session (read it after)."""
    from xcski.store.db import session_scope
    from xcski.store.models import Job

    with session_scope(database_url) as db:
        job = db.get(Job, job_id)
        assert job is not None
        db.expunge(job)
        return job


def demo_reset(data: Path) -> tuple[str, str]:
    """``xcski demo --reset`` into the data folder ``data``, as a coach runs it (no admin variables, so
    the demo makes its own login); returns the "email", "password" it prints."""
    import re

    env = server_env(data)
    env.pop("XCSKI_ADMIN_EMAIL")
    env.pop("XCSKI_ADMIN_PASSWORD")
    r = subprocess.run([*XCSKI, "demo", "--reset"], env=env, capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr
    m = re.search(r"^demo login: (\S+) / (\S+)$", r.stdout, re.M)
    assert m, r.stdout
    return m.group(1), m.group(2)


def built_demo(tmp_path_factory: Any, into: Path) -> tuple[str, str]:
    """A data folder with the demo (``xcski demo --reset``) at ``into``; returns its "email", "password".

    The demo costs minutes of engine work, and several test modules read it (test_demo, the
    at-a-glance pages): it is built once per test run, under a lock shared by the xdist workers, and
    each caller gets its own copy, which it may change. ``XCSKI_TEST_DEMO_DIR`` (with
    ``XCSKI_TEST_DEMO_LOGIN`` = "email password") names a folder built before. On a PostgreSQL pass
    the database is not in the folder, so the demo is built for each caller.
    """
    import fcntl
    import shutil

    given = os.environ.get("XCSKI_TEST_DEMO_DIR")
    if given:
        shutil.copytree(given, into, ignore=shutil.ignore_patterns("server-*.log", "*.lock"))
        email, password = os.environ["XCSKI_TEST_DEMO_LOGIN"].split(maxsplit=1)  # a password may hold spaces
        return email, password

    if os.environ.get("XCSKI_TEST_DATABASE_URL"):
        return demo_reset(into)
    base = Path(tmp_path_factory.getbasetemp())
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    with open(shared / "demo.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # the other workers wait for the one that builds
        login = shared / "demo-login.txt"
        if not login.exists():
            login.write_text(" ".join(demo_reset(shared / "demo-data")))
        shutil.copytree(shared / "demo-data", into, ignore=shutil.ignore_patterns("server-*.log", "*.lock"))
        email, password = login.read_text().split(maxsplit=1)
    return email, password
