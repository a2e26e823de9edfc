"""Small integer counters in a memory-mapped file, shared by the server processes of one host.

Reading one costs no system call (the file is mapped), so a web process may read it on every
request: the token caches' auth epoch (store.accounts) and the web processes' connection counts
(api.balance) use it.
"""

from __future__ import annotations

import fcntl
import mmap
import os
from pathlib import Path

WIDTH = 8  # bytes per counter, little-endian unsigned


def reset_counters(path: Path, n: int) -> None:
    """(Re)create ``path`` with ``n`` counters at zero, atomically: for the process that starts the
    others, before it starts them."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(b"\0" * (WIDTH * n))
    os.replace(tmp, path)


class SharedCounters:
    """``n`` counters in ``path``; ``create`` makes the file (zeros) where it is missing or short,
    otherwise a file holding fewer than ``n`` counters is refused."""

    def __init__(self, path: Path, n: int, create: bool = False) -> None:
        self.path, self.n = path, n
        if create:
            path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path, os.O_RDWR | (os.O_CREAT if create else 0), 0o600)
        try:
            if os.fstat(fd).st_size < WIDTH * n:
                if not create:
                    raise ValueError(f"{path} holds fewer than {n} counters")
                os.pwrite(fd, b"\0" * (WIDTH * n), 0)  # concurrent creators all write zeros
            self._map = mmap.mmap(fd, WIDTH * n)
        finally:
            os.close(fd)

    def get(self, i: int) -> int:
        return int.from_bytes(self._map[i * WIDTH : (i + 1) * WIDTH], "little")

    def values(self) -> list[int]:
        return [self.get(i) for i in range(self.n)]

    def set(self, i: int, value: int) -> None:
        """For a counter only one process writes (its own slot)."""
        self._map[i * WIDTH : (i + 1) * WIDTH] = value.to_bytes(WIDTH, "little")

    def increment(self, i: int) -> None:
        """For a counter every process may bump: read-increment-write under an exclusive lock."""
        with open(self.path, "r+b") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            self.set(i, self.get(i) + 1)
            self._map.flush()
