"""`xcski serve | migrate | create-coach | selftest`."""

from __future__ import annotations

import argparse
import getpass
import json
import logging
import os
import socket
import sys
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from xcski.settings import load_settings

if TYPE_CHECKING:
    import uvicorn
    from fastapi import FastAPI


def _setup_logging() -> None:
    logging.basicConfig(
        level=os.environ.get("XCSKI_LOG_LEVEL", "INFO"),
        format="%(asctime)s %(levelname)s %(name)s %(message)s",
        stream=sys.stderr,
    )


class PortInUse(RuntimeError):
    pass


def refuse_if_port_in_use(host: str, port: int) -> None:
    """Stop with a sentence when anything listens on ``host:port`` already.

    Our web processes share their port with SO_REUSEPORT, and the kernel lets any later process of the
    same user that also sets it join: a second ``xcski serve`` (of any data folder) then took half the
    connections, and logins to one server were answered by the other (issue #16). A bind without
    SO_REUSEPORT conflicts with every socket on the port, so it is the check.
    """
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    probe = socket.socket(family, socket.SOCK_STREAM)
    try:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a port in TIME_WAIT is free
        probe.bind((host, port))
    except OSError as exc:
        raise PortInUse(
            f"cannot listen on {host}:{port}: the port is in use ({exc.strerror or exc}); another XC Ski"
            " Lab server or another program listens there. Stop it, or choose another port with"
            " XCSKI_PORT or --port."
        ) from None
    finally:
        probe.close()


def hold_port(host: str, port: int) -> socket.socket:
    """A bound, never-listening SO_REUSEPORT socket that keeps the port ours while web processes
    (re)start: a second server's check then finds the port taken even between two web processes."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    guard = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    # SO_REUSEPORT lets our web processes join it; no SO_REUSEADDR, or the check's probe (which sets it
    # so that a port in TIME_WAIT counts as free) could bind beside it.
    guard.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    guard.bind((host, port))
    return guard


def cmd_serve(args: argparse.Namespace) -> int:
    from xcski.api.app import create_app
    from xcski.store.bootstrap import ensure_database, ensure_first_admin

    _setup_logging()
    settings = load_settings()
    host = args.host or settings.host
    port = args.port or settings.port
    try:
        refuse_if_port_in_use(host, port)
    except PortInUse as exc:
        print(f"xcski serve: {exc}", file=sys.stderr, flush=True)
        return _PORT_IN_USE
    guard = hold_port(host, port) if settings.web_workers > 1 else None
    ensure_database(settings)
    admin = ensure_first_admin(settings)
    if admin is not None:
        if admin.password:
            print(
                f"first admin: {admin.email} / {admin.password}  (shown once; change it in the app)",
                flush=True,
            )
        else:
            print(f"first admin: {admin.email} (password from XCSKI_ADMIN_PASSWORD)", flush=True)
    if args.demo_if_empty:
        from xcski.commands.demo import load_demo_if_empty

        if admin is not None:
            load_demo_if_empty(
                settings, email=admin.email, password=admin.password or os.environ.get("XCSKI_ADMIN_PASSWORD")
            )
        else:
            load_demo_if_empty(settings)
    print(f"XC Ski Lab on http://{host}:{port}  (API docs: http://{host}:{port}/docs)", flush=True)
    if guard is not None:
        try:
            return _serve_processes(host, port, settings.web_workers, settings.data_dir)
        finally:
            guard.close()
    app = create_app(settings)
    server = _stop_aware_server(app, host=host, port=port)
    run_to_the_end(server, app)
    return 0 if server.started else _STARTUP_FAILURE


_STARTUP_FAILURE = 3  # what uvicorn.run exits with when the app or its socket did not start
_PORT_IN_USE = 1  # as when a web process cannot bind (_BIND_FAILED stops the supervisor with 1)


def _stop_aware_server(app: FastAPI, **config: Any) -> uvicorn.Server:
    """A uvicorn server that tells the app at once when it is told to stop (SIGTERM, Ctrl-C).

    uvicorn runs the app's shutdown only after its open connections are done, which can take long
    (an upload in flight) or be cut short by a supervisor's SIGKILL. The app's StopFlag, set here
    in the signal handler, lets the job dispatcher give its running jobs back uncounted right away
    and ends the job event streams, which would otherwise hold the shutdown until their jobs end
    (jobs.dispatcher).
    """
    import uvicorn

    stopping = app.state.stopping

    class StopAwareServer(uvicorn.Server):
        def handle_exit(self, sig: int, frame: FrameType | None) -> None:
            stopping.set()
            super().handle_exit(sig, frame)

    return StopAwareServer(uvicorn.Config(app, log_level="warning", access_log=False, **config))


def run_to_the_end(server: uvicorn.Server, app: FastAPI, sockets: list[socket.socket] | None = None) -> None:
    """Serve until told to stop, then stop the app's job dispatcher, whatever way uvicorn ended.

    uvicorn skips the app's shutdown when the stop signal arrives during its start-up (it checks
    ``should_exit`` after the lifespan's start and returns), and afterwards re-raises the signal it
    caught under the handler it found (the default: SIGTERM ends the process at once). A Ctrl-C that
    reached a web process just after its dispatcher had claimed a job then ended the process while
    the dispatcher thread was still giving the job back: the job stayed "running" and its next start
    counted an attempt. So the handler found is uvicorn's own (a signal then only marks the server
    as stopping, before, during and after ``run``), and the dispatcher is stopped here, after ``run``
    (``SingleDispatcher.stop`` is idempotent: a second call after the lifespan's is a no-op)."""
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, server.handle_exit)
    try:
        server.run(sockets=sockets)
    finally:
        app.state.stopping.set()
        dispatcher = getattr(app.state, "dispatcher", None)
        if dispatcher is not None:
            dispatcher.stop()


def _exit_with_supervisor(supervisor: int) -> None:
    """Stop this web process (gracefully, SIGTERM to itself) once its supervisor is gone, however it
    died: otherwise a SIGKILLed ``xcski serve`` would leave processes answering on its port, one of
    them holding the dispatcher lock."""
    import signal
    import threading

    def watch() -> None:
        while os.getppid() == supervisor:
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="xcski-supervisor-watch", daemon=True).start()


def _web_process(host: str, port: int, supervisor: int, slots_path: str, index: int, n: int) -> None:
    """One of several web processes: its own listening socket on the shared port (SO_REUSEPORT).

    uvicorn's ``workers=N`` shares one listening socket, and the processes race to accept from it;
    with a socket per process the kernel assigns each connection to one of them by a hash of its
    addresses. Measured with ``benchmarks/api_load.py --clients 50 --seconds 30 --web-workers 2``,
    alternating runs: 806–811 req/s and p99 96–100 ms against 680–692 req/s and 120–123 ms; with
    Nagle also off (see listening_socket), 1026 req/s and p99 96 ms over 60 s. The hash can split
    long-lived connections unevenly (30/21 measured); api.balance evens them out (26/25, p99 80 ms).
    The app is built from the environment, as in every process; exactly one process runs the job
    dispatcher (jobs.dispatcher.SingleDispatcher)."""
    from xcski.api.app import create_app

    _setup_logging()
    _exit_with_supervisor(supervisor)
    try:
        sock = listening_socket(host, port)
    except OSError as exc:
        print(f"xcski serve: cannot listen on {host}:{port}: {exc}", file=sys.stderr, flush=True)
        sys.exit(_BIND_FAILED)
    from xcski.api.balance import ConnectionSlots, balance_connections

    app = create_app()
    server = _stop_aware_server(app)
    slots = ConnectionSlots(Path(slots_path), index, n)
    balance_connections(slots, lambda: len(server.server_state.connections))
    run_to_the_end(server, app, sockets=[sock])


_BIND_FAILED = 3


def listening_socket(host: str, port: int) -> socket.socket:
    """A TCP listening socket that other processes of this user may share (SO_REUSEPORT)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto must say TCP: asyncio sets TCP_NODELAY on accepted connections only when the socket's
    # proto is IPPROTO_TCP (asyncio.base_events._set_nodelay), and a socket made with proto 0 (as
    # uvicorn's own bind_socket does) leaves Nagle on. Each response then waited for the client's
    # delayed ACK: 44 ms per keep-alive request, measured.
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        sock.bind((host, port))
        sock.listen(2048)
    except OSError:
        sock.close()
        raise
    return sock


def _serve_processes(host: str, port: int, n: int, data_dir: Path) -> int:
    """Supervise ``n`` web processes: restart one that dies, stop all on SIGTERM/SIGINT."""
    import multiprocessing
    import signal
    import threading

    from xcski.shared_counters import reset_counters

    log = logging.getLogger("xcski.serve")
    ctx = multiprocessing.get_context("spawn")
    stopping = threading.Event()
    # Connection counts shared by the web processes (api.balance), one file per port, beside
    # dispatcher.lock (the tmp folder is for uploads in flight and is checked to be left empty).
    slots = data_dir / f"web-connections-{port}"
    reset_counters(slots, n)

    def start(index: int) -> multiprocessing.process.BaseProcess:
        proc = ctx.Process(
            target=_web_process, args=(host, port, os.getpid(), str(slots), index, n), name="xcski-web"
        )
        proc.start()
        return proc

    def on_signal(signum: int, _frame: object) -> None:
        stopping.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    procs = [start(i) for i in range(n)]
    code = 0
    while not stopping.wait(0.5):
        for i, proc in enumerate(procs):
            # A stop heard in this round: a web process that died of the same Ctrl-C (still
            # starting, before uvicorn heard signals) is not replaced by one that would hear nothing.
            if proc.is_alive() or stopping.is_set():
                continue
            if proc.exitcode == _BIND_FAILED:
                log.error("a web process could not listen on %s:%s; stopping", host, port)
                stopping.set()
                code = 1
                break
            log.warning("web process %s exited (%s); starting another", proc.pid, proc.exitcode)
            procs[i] = start(i)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()  # SIGTERM: uvicorn finishes the requests in flight
    for proc in procs:
        proc.join(20)
        if proc.is_alive():
            proc.kill()
            proc.join(5)
    slots.unlink(missing_ok=True)
    return code


def cmd_migrate(args: argparse.Namespace) -> int:
    from xcski.store import migrate

    settings = load_settings()
    settings.ensure_dirs()
    if args.downgrade:
        migrate.downgrade(settings.database_url, args.downgrade)
    else:
        migrate.upgrade(settings.database_url, args.revision)
    print(f"database at revision {migrate.current_revision(settings.database_url)}")
    return 0


def cmd_create_coach(args: argparse.Namespace) -> int:
    from sqlalchemy import select

    from xcski.store import accounts
    from xcski.store.bootstrap import ensure_database
    from xcski.store.db import session_scope
    from xcski.store.models import Team

    settings = load_settings()
    ensure_database(settings)
    password = args.password or os.environ.get("XCSKI_NEW_PASSWORD") or getpass.getpass("password: ")
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team).where(Team.name == args.team))
        if team is None:
            team = accounts.create_team(db, args.team)
        try:
            coach = accounts.create_coach(db, team, args.email, args.name or args.email, password, args.role)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"created {coach.role} {coach.email} in team {team.name!r}")
    return 0


def cmd_selftest(args: argparse.Namespace) -> int:
    """Run a `selftest` job through the real queue and executor, without the web server."""
    from sqlalchemy import select

    from xcski.jobs.dispatcher import Dispatcher
    from xcski.jobs.executors import make_executor
    from xcski.store.bootstrap import ensure_database, ensure_first_admin
    from xcski.store.db import session_scope
    from xcski.store.models import Job, Team

    settings = load_settings()
    ensure_database(settings)
    ensure_first_admin(settings)
    with session_scope(settings.database_url) as db:
        team = db.scalar(select(Team).order_by(Team.id))
        assert team is not None
        job = Job(
            team_id=team.id,
            kind="selftest",
            params={"steps": args.steps, "seconds": args.seconds},
            trial_ids=[],
        )
        db.add(job)
        db.flush()
        job_id = job.id
    dispatcher = Dispatcher(settings, lambda: make_executor(settings))
    dispatcher.start()
    try:
        deadline = time.monotonic() + 120 + args.seconds
        while time.monotonic() < deadline:
            with session_scope(settings.database_url) as db:
                row = db.get(Job, job_id)
                assert row is not None
                job = row
                print(f"\r{job.status:10s} {job.progress * 100:5.1f}%  {job.stage:40s}", end="", flush=True)
                if job.status in ("succeeded", "failed", "cancelled"):
                    print()
                    print(
                        json.dumps(
                            {"status": job.status, "error": job.error, "result": job.result_summary}, indent=2
                        )
                    )
                    return 0 if job.status == "succeeded" else 1
            time.sleep(0.2)
        print("\nselftest timed out", file=sys.stderr)
        return 1
    finally:
        dispatcher.stop()


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("serve", help="serve the API and dashboard (migrates first)")
    p.add_argument("--host", default=None, help="address (default XCSKI_HOST or 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="port (default XCSKI_PORT or 8000)")
    p.add_argument("--demo-if-empty", action="store_true", help="load the demo data into an empty database")
    p.set_defaults(func=cmd_serve)

    p = subparsers.add_parser("migrate", help="apply database migrations (Alembic)")
    p.add_argument("--revision", default="head")
    p.add_argument("--downgrade", default=None, metavar="REV", help="downgrade to REV (e.g. -1)")
    p.set_defaults(func=cmd_migrate)

    p = subparsers.add_parser("create-coach", help="create a coach account")
    p.add_argument("email")
    p.add_argument("--name", default=None)
    p.add_argument("--team", default="My team")
    p.add_argument("--role", default="coach", choices=["admin", "coach", "viewer"])
    p.add_argument("--password", default=None, help="else XCSKI_NEW_PASSWORD or a prompt")
    p.set_defaults(func=cmd_create_coach)

    p = subparsers.add_parser("selftest", help="run a self-test job through the queue")
    p.add_argument("--steps", type=int, default=10)
    p.add_argument("--seconds", type=float, default=1.0)
    p.set_defaults(func=cmd_selftest)
