"""Keep-alive connections spread evenly over the web processes (``XCSKI_WEB_WORKERS`` > 1).

Each web process listens on its own ``SO_REUSEPORT`` socket and the kernel assigns every new
connection to one of them by a hash of its addresses, so long-lived connections may split unevenly:
50 clients split 30/21 (measured). A client waits for the process holding its connection, so the
busier process set the p99 (87-103 ms over four runs of benchmarks/api_load.py; balanced, 80-84 ms).

So each process publishes how many connections it holds in a small shared file, one slot per process.
A process holding more than its share answers its next requests with ``Connection: close`` (one per
connection over the share). The client opens a new connection for its next request (browsers,
http.client, httpx and requests all do this for an announced close), which the kernel hashes afresh,
so the counts even out within a few rounds. Nothing is closed under a client's feet: an idle
connection is never dropped, only a response announces the close.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

from xcski.shared_counters import SharedCounters

PERIOD_S = 0.2

# Connections this process should still close, one per response. Only the event loop decrements it
# (shed_one, from the request middleware) and the balancer overwrites it every PERIOD_S, so a lost
# update costs at most one close, one period late: no lock.
_shed = 0


def shed_one() -> bool:
    """Whether the response being sent should announce ``Connection: close``."""
    global _shed
    if _shed <= 0:
        return False
    _shed -= 1
    return True


class ConnectionSlots:
    """One web process's view of the shared counts (a file the supervisor made with
    shared_counters.reset_counters)."""

    def __init__(self, path: Path, index: int, n: int) -> None:
        if not 0 <= index < n:
            raise ValueError(f"web process index {index} is not in 0..{n - 1}")
        self.index, self.n = index, n
        self._counters = SharedCounters(path, n)

    def counts(self) -> list[int]:
        return self._counters.values()

    def excess(self, mine: int) -> int:
        """Publish this process's count; return how many connections it holds over its share."""
        self._counters.set(self.index, mine)
        return max(0, mine - math.ceil(sum(self.counts()) / self.n))


def balance_connections(
    slots: ConnectionSlots, count: Callable[[], int], period_s: float = PERIOD_S
) -> threading.Thread:
    """Every ``period_s``: publish ``count()`` and set how many connections to close."""

    def run() -> None:
        global _shed
        while True:
            # Replaced, not added to: closes announced last round have not all reconnected yet.
            _shed = slots.excess(count())
            time.sleep(period_s)

    thread = threading.Thread(target=run, name="xcski-connection-balance", daemon=True)
    thread.start()
    return thread
