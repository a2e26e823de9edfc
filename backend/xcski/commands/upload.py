"""`xcski upload --server URL --token T DIR [--athlete NAME] [--date D] [--session ID]`.

Bulk upload of every file in a folder into one training session of a running server, through the
REST API with a personal API token (the same route the dashboard uses, so the server's importers
check every file). One result line per file; the exit status is non-zero when any file failed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
from pathlib import Path
from typing import Any

EXIT_FAILED_FILES = 1
EXIT_USAGE = 2


class UploadError(RuntimeError):
    """The server refused a request the upload needs (bad token, missing session, ...)."""


def _detail(response: Any) -> str:
    try:
        body = response.json()
    except ValueError:
        return response.text[:300] or response.reason_phrase
    if isinstance(body, dict) and body.get("detail"):
        return str(body["detail"])
    return str(body)[:300]


def _check(response: Any, what: str) -> Any:
    if response.status_code >= 400:
        raise UploadError(f"{what}: HTTP {response.status_code}: {_detail(response)}")
    return response.json()


def _find_or_create_athlete(client: Any, name: str) -> int:
    page = _check(client.get("/api/v1/athletes", params={"q": name, "limit": 500}), "looking up the athlete")
    exact = [a for a in page["items"] if a["name"].casefold() == name.casefold()]
    if len(exact) > 1:
        raise UploadError(f"more than one athlete is called {name!r}; pass --session ID instead")
    if exact:
        return int(exact[0]["id"])
    created = _check(client.post("/api/v1/athletes", json={"name": name}), "creating the athlete")
    print(f"created athlete {name!r} (id {created['id']})")
    return int(created["id"])


def _find_or_create_session(client: Any, athlete_id: int, date: dt.date) -> int:
    params = {"athlete_id": athlete_id, "date_from": date.isoformat(), "date_to": date.isoformat()}
    page = _check(client.get("/api/v1/sessions", params=params), "looking up the session")
    if page["items"]:
        # Several sessions on one day: the most recently created one (the API lists newest first).
        return int(page["items"][0]["id"])
    created = _check(
        client.post("/api/v1/sessions", json={"athlete_id": athlete_id, "date": date.isoformat()}),
        "creating the session",
    )
    print(f"created session {date.isoformat()} (id {created['id']})")
    return int(created["id"])


def _files(folder: Path) -> list[Path]:
    # Hidden files (.DS_Store, editor swap files) are never recordings.
    return sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))


def upload_folder(
    server: str,
    token: str,
    folder: Path,
    athlete: str | None = None,
    date: dt.date | None = None,
    session_id: int | None = None,
    timeout_s: float = 600.0,
) -> list[tuple[Path, bool, str]]:
    """Upload every file of ``folder``; returns (file, ok, message) per file, in name order."""
    import httpx

    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder")
    if session_id is None and athlete is None:
        raise ValueError(
            "say where the files go: --session ID, or --athlete NAME (with --date, default today)"
        )
    headers = {"Authorization": f"Bearer {token}"}
    timeout = httpx.Timeout(timeout_s, connect=10.0)
    with httpx.Client(base_url=server.rstrip("/"), headers=headers, timeout=timeout) as client:
        _check(client.get("/api/v1/auth/me"), f"signing in to {server}")
        if session_id is None:
            assert athlete is not None
            athlete_id = _find_or_create_athlete(client, athlete)
            session_id = _find_or_create_session(client, athlete_id, date or dt.date.today())
        else:
            _check(client.get(f"/api/v1/sessions/{session_id}"), f"session {session_id}")
        results: list[tuple[Path, bool, str]] = []
        for path in _files(folder):
            try:
                with path.open("rb") as fh:  # streamed by httpx, never read whole into memory
                    r = client.post(f"/api/v1/sessions/{session_id}/trials", files={"file": (path.name, fh)})
            except (httpx.HTTPError, OSError) as exc:
                results.append((path, False, f"not sent: {exc}"))
                continue
            if r.status_code == 201:
                trial = r.json()
                results.append((path, True, f"uploaded as {trial['kind']} (trial {trial['id']})"))
            elif r.status_code == 200:
                results.append((path, True, f"already in the session (trial {r.json()['id']})"))
            else:
                results.append((path, False, f"HTTP {r.status_code}: {_detail(r)}"))
        return results


def cmd_upload(args: argparse.Namespace) -> int:
    import httpx

    token = args.token or os.environ.get("XCSKI_TOKEN")
    if not token:
        print("error: an API token is needed (--token or XCSKI_TOKEN)", file=sys.stderr)
        return EXIT_USAGE
    try:
        date = dt.date.fromisoformat(args.date) if args.date else None
    except ValueError:
        print(f"error: --date {args.date!r} is not a date like 2026-02-01", file=sys.stderr)
        return EXIT_USAGE
    try:
        results = upload_folder(args.server, token, Path(args.dir), args.athlete, date, args.session)
    except (ValueError, UploadError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except httpx.HTTPError as exc:
        print(f"error: cannot reach {args.server}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    failed = 0
    for path, ok, message in results:
        print(f"{'ok  ' if ok else 'FAIL'}  {path.name}: {message}")
        failed += not ok
    print(
        f"{len(results) - failed} of {len(results)} files uploaded" + (f", {failed} failed" if failed else "")
    )
    return EXIT_FAILED_FILES if failed else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("upload", help="upload every file of a folder into a training session")
    p.add_argument("dir", metavar="DIR", help="folder whose files are uploaded (not recursive)")
    p.add_argument("--server", required=True, help="server address, e.g. http://127.0.0.1:8000")
    p.add_argument("--token", default=None, help="personal API token (default XCSKI_TOKEN)")
    p.add_argument("--athlete", default=None, help="athlete name (created when missing)")
    p.add_argument(
        "--date", default=None, help="session date YYYY-MM-DD (default today; created when missing)"
    )
    p.add_argument("--session", type=int, default=None, help="upload into this existing session id instead")
    p.set_defaults(func=cmd_upload)
