"""Several web server processes (XCSKI_WEB_WORKERS): one job dispatcher among them, handed over when
its process dies, and every process answers."""

from __future__ import annotations

import http.client
import socket
import subprocess
import threading
import time
from typing import Any

import httpx
import psutil

from ..support import XCSKI, live_server, login, server_env


def _web_processes(
    supervisor: int, n: int, timeout: float = 60
) -> list[psutil.Process]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        children = [
            p
            for p in psutil.Process(supervisor).children()
            if "resource_tracker" not in " ".join(p.cmdline())
        ]
        if len(children) == n:
            return children
        time.sleep(0.2)
    raise AssertionError(f"expected {n} web processes under {supervisor}")


def _pool_of(process: psutil.Process) -> list[psutil.Process]:
    return [
        p for p in process.children() if "resource_tracker" not in " ".join(p.cmdline())
    ]


def _job(url: str, headers: dict[str, str], job_id: int) -> dict[str, Any]:
    # A fresh connection each time: a kept-alive one may belong to the process this test kills.
    for _ in range(50):
        try:
            return httpx.get(
                f"{url}/api/v1/jobs/{job_id}", headers=headers, timeout=10
            ).json()
        except httpx.TransportError:
            time.sleep(0.2)
    raise AssertionError("the server stopped answering")


_HEALTH = b"GET /api/v1/health HTTP/1.1\r\nHost: test\r\n\r\n"


def _answered_by_all(
    port: int, web: list[psutil.Process], request: bytes, status: int, n: int = 20
) -> list[int]:
    """Open ``n`` connections at once, count the connections each web process accepted, then send
    ``request`` on each and check every answer has ``status``.

    The kernel completes the handshakes before any process accepts, and each process listens on its
    own SO_REUSEPORT socket, so the kernel picks one by a hash of the connection's addresses:
    P(one of two processes gets fewer than 3 of 20) ≈ 0.04 %. The owners are counted before any
    answer, since an answer may close its connection (api.balance)."""
    burst = [socket.create_connection(("127.0.0.1", port), timeout=10) for _ in range(n)]
    try:
        owners = [0] * len(web)
        for sock in burst:
            pid = _owner(web, port, sock.getsockname()[1])
            owners[[p.pid for p in web].index(pid)] += 1
        for sock in burst:
            sock.sendall(request)
        for sock in burst:
            head = sock.recv(65536)
            assert head.startswith(f"HTTP/1.1 {status}".encode()), head[:200]
    finally:
        for sock in burst:
            sock.close()
    return owners


def _owner(web: list[psutil.Process], port: int, client_port: int, timeout: float = 10) -> int:
    """The web process that accepted the connection from ``client_port`` (waits for the accept)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for p in web:
            for k in p.net_connections("tcp"):
                if k.laddr.port == port and k.raddr and k.raddr.port == client_port:
                    return p.pid
        time.sleep(0.01)
    raise AssertionError(f"no web process accepted the connection from port {client_port}")


def _wait(
    url: str,
    headers: dict[str, str],
    job_id: int,
    until: tuple[str, ...],
    timeout: float,
) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = _job(url, headers, job_id)
        if job["status"] in until:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} still {job['status']}")


def test_two_web_processes_run_one_dispatcher_and_hand_it_over(tmp_path) -> None:
    data = tmp_path / "data"
    with live_server(data, XCSKI_WEB_WORKERS="2", XCSKI_WORKERS="1") as server:
        assert server.proc is not None
        web = _web_processes(server.proc.pid, 2)
        with httpx.Client(base_url=server.url, timeout=60) as c:
            h = login(c)
            quick = c.post(
                "/api/v1/jobs",
                json={"kind": "selftest", "params": {"steps": 4}},
                headers=h,
            )
        done = _wait(server.url, h, quick.json()["id"], ("succeeded", "failed"), 120)
        assert done["status"] == "succeeded" and done["attempts"] == 1
        # Exactly one web process dispatches: it alone has a job pool, and the lock file names it.
        holders = [p for p in web if _pool_of(p)]
        assert len(holders) == 1, [(p.pid, _pool_of(p)) for p in web]
        holder = holders[0]
        assert (data / "dispatcher.lock").read_text().strip().endswith(f":{holder.pid}")
        # Both processes answer, and a burst of connections is spread over them (_answered_by_all).
        owners = _answered_by_all(server.port, web, _HEALTH, 200)
        assert min(owners) >= 3, owners

        # The dispatching process dies mid-job: the other one takes the lock, re-queues the job and
        # runs it to its end (a second attempt); no job is run by two dispatchers at once.
        with httpx.Client(base_url=server.url, timeout=60) as c:
            long = c.post(
                "/api/v1/jobs",
                json={"kind": "selftest", "params": {"steps": 20, "seconds": 3}},
                headers=h,
            ).json()
        _wait(server.url, h, long["id"], ("running",), 60)
        pool = _pool_of(holder)
        holder.kill()
        holder.wait(10)
        finished = _wait(server.url, h, long["id"], ("succeeded", "failed"), 120)
        assert finished["status"] == "succeeded" and finished["attempts"] == 2, finished
        new_holder = (data / "dispatcher.lock").read_text().strip()
        assert not new_holder.endswith(f":{holder.pid}")
        # The supervisor replaced the dead process: two web processes again, one of them new, and
        # both answer.
        replaced = _web_processes(server.proc.pid, 2)
        assert holder.pid not in {p.pid for p in replaced}
        _answered_by_all(server.port, replaced, _HEALTH, 200)
        # The dead process's pool workers did not outlive it.
        time.sleep(3)
        assert not [
            p for p in pool if p.is_running() and p.status() != psutil.STATUS_ZOMBIE
        ]


def test_several_web_processes_stop_with_a_clear_error_when_the_port_is_taken(
    tmp_path,
) -> None:
    # Another program listens on the port without SO_REUSEPORT: every web process fails to bind, and
    # the supervisor stops with the reason instead of restarting them for ever.
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        env = server_env(tmp_path / "data", XCSKI_PORT=str(port), XCSKI_WEB_WORKERS="2")
        done = subprocess.run(
            [*XCSKI, "serve"], env=env, capture_output=True, text=True, timeout=120
        )
    assert done.returncode == 1, done.stderr[-2000:]
    assert f"cannot listen on 127.0.0.1:{port}" in done.stderr


def test_connections_accepted_on_a_web_process_socket_have_nagle_off() -> None:
    # asyncio turns Nagle off on accepted connections only for sockets whose proto is IPPROTO_TCP;
    # with Nagle on, every keep-alive response waited 40 ms for the client's delayed ACK.
    import asyncio

    from xcski.commands.server import listening_socket

    sock = listening_socket("127.0.0.1", 0)
    port = sock.getsockname()[1]
    nodelay: list[int] = []

    class Probe(asyncio.Protocol):
        def connection_made(self, transport: asyncio.BaseTransport) -> None:
            accepted = transport.get_extra_info("socket")
            nodelay.append(accepted.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY))
            transport.close()

    async def accept_one() -> None:
        server = await asyncio.get_running_loop().create_server(Probe, sock=sock)
        async with server:
            _, writer = await asyncio.open_connection("127.0.0.1", port)
            for _ in range(100):
                if nodelay:
                    break
                await asyncio.sleep(0.05)
            writer.close()

    asyncio.run(accept_one())
    assert nodelay and nodelay[0] != 0, nodelay


def test_web_processes_exit_when_their_supervisor_is_killed(tmp_path) -> None:
    # SIGKILL leaves the supervisor no chance to stop its web processes; they notice and stop
    # themselves, so nothing keeps answering on the port or holding the dispatcher lock.
    with live_server(
        tmp_path / "data", XCSKI_WEB_WORKERS="2", XCSKI_WORKERS="1"
    ) as server:
        assert server.proc is not None
        web = _web_processes(server.proc.pid, 2)
        server.proc.kill()
        server.proc.wait(10)
        gone, alive = psutil.wait_procs(web, timeout=30)
        assert not alive, [p.pid for p in alive]
        with socket.socket() as probe:
            assert probe.connect_ex(("127.0.0.1", server.port)) != 0, (
                "nothing answers on the port"
            )


def test_a_logout_reaches_every_web_process_at_once(tmp_path) -> None:
    """Each web process caches resolved tokens (store.accounts.PRINCIPAL_TTL_S, 2 s by default); a
    logout handled by one process must not leave the token valid in the other until its entry expires.

    The cache is made to trust an entry for 10 minutes here, so a 401 from every process within the
    test can only come from the logout reaching them (no timing assumption on a loaded machine)."""
    env = {"XCSKI_WEB_WORKERS": "2", "XCSKI_WORKERS": "1", "XCSKI_PRINCIPAL_TTL_S": "600"}
    with live_server(tmp_path / "data", **env) as server:
        assert server.proc is not None
        web = _web_processes(server.proc.pid, 2)
        with httpx.Client(base_url=server.url, timeout=60) as c:
            h = login(c)
        me = (
            f"GET /api/v1/auth/me HTTP/1.1\r\nHost: test\r\n"
            f"Authorization: {h['Authorization']}\r\n\r\n"
        ).encode()
        # Both processes have now resolved (and cached) the token.
        assert min(_answered_by_all(server.port, web, me, 200)) >= 3
        with httpx.Client(base_url=server.url, timeout=60) as c:
            assert c.post("/api/v1/auth/logout", headers=h).status_code == 204
        # Long before their cached entries expire, both processes refuse it.
        started = time.monotonic()
        owners = _answered_by_all(server.port, web, me, 401)
        assert time.monotonic() - started < 600
        assert min(owners) >= 3, owners



def test_keep_alive_connections_even_out_over_the_web_processes(tmp_path) -> None:
    """The kernel's hash may give one process most of the long-lived connections; the busier
    process then answers with Connection: close until both hold their share (api.balance), and
    the clients reconnect without an error."""
    with live_server(tmp_path / "data", XCSKI_WEB_WORKERS="2", XCSKI_WORKERS="1") as server:
        assert server.proc is not None
        web = _web_processes(server.proc.pid, 2)
        busy = web[0].pid
        # Deliberately uneven: keep 16 connections that landed on one process and 4 on the other.
        keep: dict[int, list[http.client.HTTPConnection]] = {p.pid: [] for p in web}
        want = {busy: 16, web[1].pid: 4}
        spare: list[http.client.HTTPConnection] = []
        deadline = time.monotonic() + 60
        while any(len(keep[pid]) < want[pid] for pid in want):
            assert time.monotonic() < deadline, {pid: len(c) for pid, c in keep.items()}
            # Connected, no request yet: only an answer can announce a close.
            conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
            conn.connect()
            assert conn.sock is not None
            pid = _owner(web, server.port, conn.sock.getsockname()[1])
            if len(keep[pid]) < want[pid]:
                keep[pid].append(conn)
            else:
                spare.append(conn)
        for conn in spare:
            conn.close()
        conns = [c for cs in keep.values() for c in cs]
        errors: list[str] = []
        reconnects = [0] * len(conns)
        stop = time.monotonic() + 4

        def client(k: int) -> None:
            conn = conns[k]
            while time.monotonic() < stop:
                before = conn.sock
                try:
                    conn.request("GET", "/api/v1/health")
                    r = conn.getresponse()
                    r.read()
                    if r.status != 200:
                        errors.append(f"status {r.status}")
                except (OSError, http.client.HTTPException) as exc:
                    errors.append(repr(exc))
                    return
                if before is None:  # http.client reopened the connection closed by the last answer
                    reconnects[k] += 1
                time.sleep(0.01)

        threads = [threading.Thread(target=client, args=(k,)) for k in range(len(conns))]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert errors == []
        assert sum(reconnects) >= 6, reconnects  # at least (16 - 4) / 2 closes were announced
        held = {p.pid: 0 for p in web}
        for conn in conns:
            if conn.sock is not None:
                held[_owner(web, server.port, conn.sock.getsockname()[1])] += 1
        assert sum(held.values()) >= 18, held
        assert max(held.values()) - min(held.values()) <= 4, held
        for conn in conns:
            conn.close()
