"""Keep-alive connections spread evenly over the web processes (``XCSKI_WEB_WORKERS`` > 1).

Each web process listens on its own ``SO_REUSEPORT`` socket and the kernel assigns every new
connection to one of them by a hash of its addresses, so 50 long-lived connections split 30/20 as
often as 25/25. A client waits for the process holding its connection: with 50 clients on two cores
the busier process answered at p50 58 ms and the other at 41 ms (benchmarks/api_load.py), and the
busier one set the p99.

So each process publishes how many connections it holds in a small shared file, one slot per process.
A process holding more than its share answers its next requests with ``Connection: close`` (one per
connection over the share). The client opens a new connection for its next request (browsers,
http.client, httpx and requests all do this for an announced close), which the kernel hashes afresh,
so the counts even out within a few rounds. Nothing is closed under a client's feet: an idle
connection is never dropped, only a response announces the close.
"""

from __future__ import annotations

import math
import mmap
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

SLOT = 8  # bytes per process: its connection count, little-endian
PERIOD_S = 0.2

_shed = 0  # connections this process should still close, one per response (see shed_one)
_shed_lock = threading.Lock()


def shed_one() -> bool:
    """Whether the response being sent should announce ``Connection: close``."""
    global _shed
    if _shed <= 0:  # the common case: no lock taken
        return False
    with _shed_lock:
        if _shed <= 0:
            return False
        _shed -= 1
        return True


def create_slots(path: Path, n: int) -> None:
    """The shared file for ``n`` web processes, all counts zero (the supervisor makes it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(b"\0" * (SLOT * n))
    os.replace(tmp, path)


class ConnectionSlots:
    """One web process's view of the shared counts."""

    def __init__(self, path: Path, index: int, n: int) -> None:
        if not 0 <= index < n:
            raise ValueError(f"web process index {index} is not in 0..{n - 1}")
        self.index, self.n = index, n
        fd = os.open(path, os.O_RDWR)
        try:
            if os.fstat(fd).st_size < SLOT * n:
                raise ValueError(f"{path} holds fewer than {n} slots")
            self._map = mmap.mmap(fd, SLOT * n)
        finally:
            os.close(fd)

    def counts(self) -> list[int]:
        return [int.from_bytes(self._map[k * SLOT : (k + 1) * SLOT], "little") for k in range(self.n)]

    def excess(self, mine: int) -> int:
        """Publish this process's count; return how many connections it holds over its share."""
        o = self.index * SLOT
        self._map[o : o + SLOT] = mine.to_bytes(SLOT, "little")
        share = math.ceil(sum(self.counts()) / self.n)
        return max(0, mine - share)


def balance_connections(
    slots: ConnectionSlots, count: Callable[[], int], period_s: float = PERIOD_S
) -> threading.Thread:
    """Every ``period_s``: publish ``count()`` and set how many connections to close."""

    def run() -> None:
        global _shed
        while True:
            excess = slots.excess(count())
            with _shed_lock:
                # Replaced, not added to: closes announced last round have not all reconnected yet.
                _shed = excess
            time.sleep(period_s)

    thread = threading.Thread(target=run, name="xcski-connection-balance", daemon=True)
    thread.start()
    return thread
