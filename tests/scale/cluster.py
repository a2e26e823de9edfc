"""Real processes for the scale-out tests: a throw-away PostgreSQL cluster and a Dask scheduler with
workers on loopback, each in its own process group so a test can kill one as a crash would."""

from __future__ import annotations

import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

from ..support import free_port

BIN = Path(sys.executable).parent


def _wait_port(port: int, proc: subprocess.Popen[bytes], log: Path, timeout: float = 60.0) -> None:
    import socket

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"process exited ({proc.returncode}): {log.read_text()[-3000:]}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise RuntimeError(f"nothing listens on port {port} after {timeout}s: {log.read_text()[-3000:]}")


class Proc:
    """A child process in its own session, logging to a file."""

    def __init__(self, argv: list[str], log: Path, env: dict[str, str] | None = None) -> None:
        self.argv, self.log = argv, log
        self._log = open(log, "ab")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            argv, env=env, stdout=self._log, stderr=self._log, start_new_session=True
        )

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(15)

    def stop(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.kill()
        self._log.close()


class DaskCluster:
    """`dask scheduler` + N `dask worker --nthreads 1` on loopback, free ports."""

    def __init__(self, workdir: Path, n_workers: int = 2, allowed_failures: int | None = None) -> None:
        self.workdir = workdir
        workdir.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.env = dict(os.environ)
        # Workers can unpickle functions defined in the test modules (tests/ is not installed).
        repo = str(Path(__file__).resolve().parents[2])
        self.env["PYTHONPATH"] = os.pathsep.join(p for p in (repo, os.environ.get("PYTHONPATH", "")) if p)
        if allowed_failures is not None:
            # How many worker deaths a task survives before Dask gives up with KilledWorker.
            self.env["DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES"] = str(allowed_failures)
        self.scheduler: Proc | None = None
        self.workers: dict[str, Proc] = {}  # worker address -> process
        self.n_workers = n_workers

    def start_scheduler(self) -> None:
        argv = [
            str(BIN / "dask"),
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--no-dashboard",
            "--no-show",
        ]
        self.scheduler = Proc(argv, self.workdir / "scheduler.log", self.env)
        _wait_port(self.port, self.scheduler.proc, self.scheduler.log)

    def start_worker(self) -> str:
        port = free_port()
        name = f"w{len(self.workers)}-{port}"
        argv = [
            str(BIN / "dask"),
            "worker",
            self.address,
            "--nthreads",
            "1",
            "--nworkers",
            "1",
            "--host",
            "127.0.0.1",
            "--worker-port",
            str(port),
            "--no-dashboard",
            "--name",
            name,
            "--local-directory",
            str(self.workdir / name),
            "--death-timeout",
            "120",
        ]
        proc = Proc(argv, self.workdir / f"{name}.log", self.env)
        address = f"tcp://127.0.0.1:{port}"
        self.workers[address] = proc
        _wait_port(port, proc.proc, proc.log, timeout=90)
        return address

    def replace_workers(self) -> None:
        """New worker processes for the current ones, as compose's `restart: unless-stopped` does:
        a Dask worker that loses its scheduler shuts itself down instead of waiting for it."""
        old = list(self.workers.values())
        self.workers.clear()
        for proc in old:
            proc.stop()
        for _ in old:
            self.start_worker()
        self.wait_workers(len(old))

    def start(self) -> DaskCluster:
        self.start_scheduler()
        for _ in range(self.n_workers):
            self.start_worker()
        self.wait_workers(self.n_workers)
        return self

    def client(self):  # type: ignore[no-untyped-def]
        from distributed import Client

        return Client(self.address, set_as_default=False, timeout="30s")

    def wait_workers(self, n: int, timeout: float = 90.0) -> None:
        with self.client() as c:
            c.wait_for_workers(n, timeout=timeout)

    def stop(self) -> None:
        for proc in self.workers.values():
            proc.stop()
        if self.scheduler is not None:
            self.scheduler.stop()


class PostgresCluster:
    """initdb + pg_ctl in a temp dir on a free port, as the `postgres` user when run as root."""

    def __init__(self) -> None:
        dirs = sorted(glob.glob("/usr/lib/postgresql/*/bin"))
        dirs = [d for d in dirs if os.access(os.path.join(d, "initdb"), os.X_OK)]
        if not dirs:
            raise RuntimeError("PostgreSQL server binaries missing: run scripts/test-system-deps.sh")
        self.bindir = Path(dirs[-1])
        self.tmp = Path(tempfile.mkdtemp(prefix="xcski-pgtest."))
        self.data = self.tmp / "data"
        self.port = free_port()
        self.prefix: list[str] = []
        if os.geteuid() == 0:  # initdb refuses root
            shutil.chown(self.tmp, "postgres", "postgres")
            self.prefix = ["runuser", "-u", "postgres", "--"]

    def _run(self, *argv: str) -> None:
        r = subprocess.run([*self.prefix, *argv], capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            raise RuntimeError(f"{argv[0]} failed: {r.stdout}{r.stderr}")

    def start(self) -> PostgresCluster:
        self._run(
            str(self.bindir / "initdb"), "-D", str(self.data), "-U", "postgres", "-A", "trust", "-E", "UTF8"
        )
        opts = f"-p {self.port} -c listen_addresses=127.0.0.1 -k {self.tmp} -c fsync=off"
        self._run(
            str(self.bindir / "pg_ctl"),
            "-D",
            str(self.data),
            "-l",
            str(self.tmp / "server.log"),
            "-w",
            "-t",
            "60",
            "-o",
            opts,
            "start",
        )
        return self

    def create_owned_database(self, user: str, database: str) -> str:
        """A role and a database it owns (as the postgres image does from POSTGRES_USER/POSTGRES_DB)."""
        base = ["-h", "127.0.0.1", "-p", str(self.port), "-U", "postgres"]
        self._run(str(self.bindir / "createuser"), *base, user)
        self._run(str(self.bindir / "createdb"), *base, "-O", user, database)
        return f"127.0.0.1:{self.port}"

    def stop(self) -> None:
        subprocess.run(
            [*self.prefix, str(self.bindir / "pg_ctl"), "-D", str(self.data), "-m", "immediate", "stop"],
            capture_output=True,
            timeout=60,
        )
        shutil.rmtree(self.tmp, ignore_errors=True)


def wait_health(url: str, proc: subprocess.Popen[bytes], log: Path, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"app exited: {log.read_text()[-3000:]}")
        try:
            if httpx.get(url + "/api/v1/health", timeout=1).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise RuntimeError(f"app not healthy after {timeout}s: {log.read_text()[-3000:]}")
