"""Schemathesis over the whole OpenAPI against `xcski serve` (a fresh data folder, real HTTP, signed
in with a real token): no request answers a server error, and every answer matches what the OpenAPI
documents (status code, content type, headers, body schema).

Bounded to EXAMPLES cases per operation (positive and negative ones, ~1900 requests in ~2 minutes on
a busy 2-core machine) with a fixed seed, so a failure replays the same way; set XCSKI_FUZZ_SEED to
explore other inputs and XCSKI_FUZZ_EXAMPLES for a longer run.

One operation is left out, on purpose and named here: POST /api/v1/auth/logout revokes the very
token the run signs in with, after which every case would test only the 401. It is covered by
tests/api/test_auth.py (logout and revocation).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from ..support import LiveServer, login

EXAMPLES = int(os.environ.get("XCSKI_FUZZ_EXAMPLES", "10"))
SEED = os.environ.get("XCSKI_FUZZ_SEED", "2")
CHECKS = (
    "not_a_server_error",
    "response_schema_conformance",
    "status_code_conformance",
    "content_type_conformance",
    "response_headers_conformance",
)
NOT_FUZZED = ("/api/v1/auth/logout",)  # see the module docstring


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("fuzz") / "data", XCSKI_WORKERS="1").start(timeout=180)
    try:
        yield live
    finally:
        live.stop()


def test_the_whole_api_has_no_server_error_and_keeps_its_documented_schema(
    server: LiveServer, tmp_path: Path
) -> None:
    with httpx.Client(base_url=server.url, timeout=60) as client:
        token = login(client)["Authorization"]
        spec = client.get("/openapi.json").json()
    n_operations = sum(len(ops) for path, ops in spec["paths"].items() if path not in NOT_FUZZED)
    argv = [sys.executable, "-m", "schemathesis.cli", "run", f"{server.url}/openapi.json"]
    argv += ["--header", f"Authorization:{token}", "--max-examples", str(EXAMPLES), "--seed", SEED]
    argv += ["--checks", ",".join(CHECKS), "--workers", "1", "--request-timeout", "60", "--no-color"]
    for path in NOT_FUZZED:
        argv += ["--exclude-path", path]
    run = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=540)
    out = run.stdout + run.stderr
    assert run.returncode == 0, out[-20_000:]
    tested = re.search(r"Tested: (\d+)", out)
    cases = re.search(r"(\d+) generated, (\d+) passed", out)
    assert tested and cases, out[-5000:]
    assert int(tested.group(1)) == n_operations, out[-5000:]  # every operation but the one named above
    assert int(cases.group(1)) == int(cases.group(2)) >= 10 * n_operations, out[-5000:]
    # The server's own log: nothing unhandled either (a 500 would also have failed a check above).
    assert "unhandled error" not in server.log_path.read_text()
