"""Encoded answers of expensive reads, keyed by what they are computed from, with ETag revalidation.

A key is built from the rows an answer depends on, read with a light column query on every request;
the answer is rebuilt only when those rows changed. So a cached answer is never stale (no TTL), and
another team's key is never the same as one's own (the team-scoped look-up runs before the key).
The cache is per process: every uvicorn worker builds its own.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

from fastapi import Request, Response
from pydantic import BaseModel


def json_bytes(content: Any) -> bytes:
    """The bytes Starlette's JSONResponse renders, so a cached answer equals an uncached one."""
    return json.dumps(
        content, ensure_ascii=False, allow_nan=False, indent=None, separators=(",", ":")
    ).encode("utf-8")


class AnswerCache:
    """A bounded, thread-safe LRU map from a key to a built value (handlers run in a threadpool)."""

    def __init__(self, maxsize: int) -> None:
        self.maxsize = maxsize
        self._items: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self._building: dict[Hashable, threading.Lock] = {}
        self.hits = 0
        self.misses = 0

    def get_or_build(self, key: Hashable, build: Callable[[], Any]) -> Any:
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                self.hits += 1
                return self._items[key]
            building = self._building.setdefault(key, threading.Lock())
        # One build per key at a time: under load, every request thread that misses a cold key would
        # otherwise build the same answer at once (measured: 8 threads x 30 ms per athlete). Builds
        # of other keys and hits never wait for it.
        with building:
            with self._lock:
                if key in self._items:
                    self._items.move_to_end(key)
                    self.hits += 1
                    return self._items[key]
                self.misses += 1
            try:
                value = build()
            except BaseException:
                with self._lock:
                    self._building.pop(key, None)
                raise
            with self._lock:  # stored before the build lock is dropped: no second build can start
                self._items[key] = value
                self._items.move_to_end(key)
                while len(self._items) > self.maxsize:
                    self._items.popitem(last=False)
                self._building.pop(key, None)
            return value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


def model_response(model: BaseModel) -> Response:
    """A handler's pydantic answer as JSON, for routes that also declare it as ``response_model``.

    Returning a Response skips FastAPI's second validation of the answer, which for a sync handler
    runs as one more threadpool round trip; the model was validated when it was built.
    """
    return Response(model.model_dump_json(), media_type="application/json")


def etag_of(key: Hashable) -> str:
    return '"' + hashlib.sha256(repr(key).encode()).hexdigest()[:32] + '"'


def conditional(request: Request, etag: str, body: Callable[[], bytes], media_type: str) -> Response:
    """200 with the body and its ETag, or 304 when the client already has this version.

    ``no-cache`` makes browsers revalidate every time, so a coach never sees an old result, and an
    unchanged one costs a 304 without a body.
    """
    headers = {"ETag": etag, "Cache-Control": "private, no-cache"}
    match = request.headers.get("if-none-match", "")
    if etag in {t.strip().removeprefix("W/") for t in match.split(",")}:
        return Response(status_code=304, headers=headers)
    return Response(body(), media_type=media_type, headers=headers)
