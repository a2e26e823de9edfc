"""Teams, coaches and bearer tokens: password hashing (argon2id) and token issue/verification."""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import secrets
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import bindparam, delete, event, func, or_, select, update
from sqlalchemy.orm import Session

from xcski.shared_counters import SharedCounters
from xcski.store.db import write_lock
from xcski.store.models import ApiToken, Coach, LoginAttempt, Team, utcnow
from xcski.store.passwords import check_password

ROLES = ("admin", "coach", "viewer")
_hasher = PasswordHasher()  # argon2id, memory-hard (RFC 9106 defaults of argon2-cffi)
# A hash to verify against when the account does not exist, so timing does not reveal which emails exist.
_DUMMY_HASH = _hasher.hash("not-a-real-password")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


def token_digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def generate_password() -> str:
    return secrets.token_urlsafe(12)


def create_team(db: Session, name: str) -> Team:
    team = Team(name=name)
    db.add(team)
    db.flush()
    return team


def create_coach(db: Session, team: Team, email: str, name: str, password: str, role: str = "coach") -> Coach:
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    check_password(password)
    coach = Coach(
        team_id=team.id,
        email=email.strip().lower(),
        name=name,
        role=role,
        password_hash=hash_password(password),
    )
    db.add(coach)
    db.flush()
    return coach


def issue_token(
    db: Session, coach: Coach | CoachInfo, kind: str, name: str = "", lifetime: dt.timedelta | None = None
) -> tuple[ApiToken, str]:
    """Create a token; the secret is returned once and only its sha256 is stored."""
    secret = "xcs_" + secrets.token_urlsafe(32)
    token = ApiToken(
        coach_id=coach.id,
        kind=kind,
        name=name,
        token_hash=token_digest(secret),
        prefix=secret[:10],
        expires_at=(utcnow() + lifetime) if lifetime else None,
    )
    db.add(token)
    db.flush()
    return token, secret


@dataclass(frozen=True)
class TokenInfo:
    """The columns of a bearer token a request needs (read with one Core select, no ORM identity map)."""

    id: int
    kind: str
    expires_at: dt.datetime | None
    last_used_at: dt.datetime | None


@dataclass(frozen=True)
class CoachInfo:
    """The signed-in coach as a plain value; CoachOut validates from it like from the ORM row."""

    id: int
    team_id: int
    email: str
    name: str
    role: str
    active: bool


_RESOLVE = (
    select(
        ApiToken.id,
        ApiToken.kind,
        ApiToken.expires_at,
        ApiToken.last_used_at,
        Coach.id,
        Coach.team_id,
        Coach.email,
        Coach.name,
        Coach.role,
        Coach.active,
    )
    .join(Coach, Coach.id == ApiToken.coach_id)
    .where(ApiToken.token_hash == bindparam("digest"))
)


def resolve_token(db: Session, secret: str) -> tuple[TokenInfo, CoachInfo] | None:
    # Every request runs this: a column select instead of loading two ORM objects halves its cost
    # (0.31 vs 0.66 ms measured on SQLite), and nothing lands in the session to autoflush later.
    row = db.execute(_RESOLVE, {"digest": token_digest(secret)}).first()
    if row is None:
        return None
    token, coach = TokenInfo(*row[:4]), CoachInfo(*row[4:])
    now = utcnow()
    if (token.expires_at is not None and token.expires_at < now) or not coach.active:
        return None
    # Touch at most once a minute: a write per request would serialise readers on SQLite.
    if token.last_used_at is None or (now - token.last_used_at).total_seconds() > 60:
        # One conditional UPDATE, committed at once: only the first of many concurrent requests with
        # this token writes, and no request keeps the write lock (SQLite) or the row lock (PostgreSQL)
        # while its handler runs. Left in the request's transaction, 50 concurrent clients sharing a
        # token queued behind each other's handlers at every minute mark until the 30 s pool timeout
        # (benchmarks/api_load.py).
        cutoff = now - dt.timedelta(seconds=60)
        db.execute(
            update(ApiToken)
            .where(
                ApiToken.id == token.id,
                or_(ApiToken.last_used_at.is_(None), ApiToken.last_used_at < cutoff),
            )
            .values(last_used_at=now)
        )
        db.commit()
    return token, coach


# Recently resolved tokens, so most requests authenticate without a query or a threadpool hop.
# Bounded staleness: an entry is trusted for PRINCIPAL_TTL_S; expiry is checked on every use; and any
# committed change to a token or coach row (logout, revocation, role or active flag) clears the cache
# of this process at once, and of every other process on this host that shares the data folder's
# epoch file (share_principal_changes) at its next request. Processes on another host (PostgreSQL) see such a
# change within PRINCIPAL_TTL_S. XCSKI_PRINCIPAL_TTL_S changes it (tests use a long one to show that a
# logout reaches the other processes through the epoch file, not through expiry).
PRINCIPAL_TTL_S = float(os.environ.get("XCSKI_PRINCIPAL_TTL_S") or 2.0)
_PRINCIPALS_MAX = 10_000
_principals: dict[str, tuple[float, int, TokenInfo, CoachInfo]] = {}
_principals_lock = threading.Lock()


# One counter in the data folder, bumped by every process that commits an auth change; an entry
# cached under an older value is a miss. (A file's mtime would not do: it ticks in jiffies, so two
# changes within a few ms could leave it unchanged.)
_epoch: SharedCounters | None = None


def share_principal_changes(path: Path) -> None:
    """Make auth changes committed by any process using ``path`` invalidate this process's cache."""
    global _epoch
    if _epoch is None or _epoch.path != path:
        _epoch = SharedCounters(path, 1, create=True)


def _epoch_value() -> int:
    return _epoch.get(0) if _epoch is not None else 0


def cached_principal(secret: str) -> tuple[TokenInfo, CoachInfo] | None:
    hit = _principals.get(token_digest(secret))
    if hit is None or time.monotonic() - hit[0] > PRINCIPAL_TTL_S or hit[1] != _epoch_value():
        return None
    _, _, token, coach = hit
    if token.expires_at is not None and token.expires_at < utcnow():
        return None
    return token, coach


def principal_epoch() -> int:
    """Read before resolving a token, and pass to remember_principal: a change committed meanwhile
    then makes the entry a miss instead of caching what was read before it."""
    return _epoch_value()


def remember_principal(secret: str, found: tuple[TokenInfo, CoachInfo], epoch: int) -> None:
    with _principals_lock:
        if len(_principals) >= _PRINCIPALS_MAX:
            _principals.clear()
        _principals[token_digest(secret)] = (time.monotonic(), epoch, *found)


def forget_principals() -> None:
    with _principals_lock:
        _principals.clear()


@event.listens_for(Session, "after_flush")
def _note_auth_change(session: Session, _ctx: object) -> None:
    changed = (*session.dirty, *session.deleted)
    if any(isinstance(obj, ApiToken | Coach | Team) for obj in changed):
        session.info["auth_changed"] = True


@event.listens_for(Session, "after_commit")
def _forget_on_auth_change(session: Session) -> None:
    if session.info.pop("auth_changed", False):
        forget_principals()
        if _epoch is not None:
            _epoch.increment(0)


@event.listens_for(Session, "after_rollback")
def _discard_auth_change(session: Session) -> None:
    session.info.pop("auth_changed", None)


def authenticate(db: Session, email: str, password: str) -> Coach | None:
    # An address is unique per team (models.Coach): the oldest active account it opens signs in.
    found = db.scalars(
        select(Coach).where(Coach.email == email.strip().lower(), Coach.active).order_by(Coach.id)
    ).all()
    if not found:
        verify_password(_DUMMY_HASH, password)
        return None
    return next((c for c in found if verify_password(c.password_hash, password)), None)


class TooManyAttempts(Exception):
    def __init__(self, retry_after_s: float) -> None:
        super().__init__(f"retry after {retry_after_s:.0f} s")
        self.retry_after_s = retry_after_s


def _login_lock_key(email: str) -> int:
    # One advisory lock per account on PostgreSQL (SQLite serialises every writer anyway).
    return int.from_bytes(hashlib.sha256(b"login:" + email.encode()).digest()[:8], "big") >> 1


def login_backoff_s(failures: int, max_failures: int, window_s: float) -> float:
    """How long a (account, address) pair waits after its last failure: nothing below
    ``max_failures``, then window/10 doubling with each further failure, never above the window."""
    if failures < max_failures:
        return 0.0
    return min(window_s, window_s / 10 * 2 ** (failures - max_failures))


def begin_login_attempt(db: Session, email: str, address: str, max_failures: int, window_s: float) -> int:
    """Check the sign-in throttle and record this attempt as one step; commits. Returns its id.

    The attempt is recorded as a failure before the password is checked and taken back on success:
    counted only after the check, 30 wrong passwords sent at once were all checked against a limit
    of 5, because each counted before any had been recorded (issue #16). The throttle is per
    (account, address) with backoff, so wrong guesses from elsewhere do not lock the real user
    out; one address guessing many accounts is capped at 4 × max_failures per window.
    """
    email = email.strip().lower()
    now = utcnow()
    since = now - dt.timedelta(seconds=window_s)
    write_lock(db, _login_lock_key(email))
    pair = db.execute(
        select(func.count(), func.max(LoginAttempt.at)).where(
            LoginAttempt.email == email, LoginAttempt.address == address, LoginAttempt.at >= since
        )
    ).one()
    by_address = db.scalar(
        select(func.count())
        .select_from(LoginAttempt)
        .where(LoginAttempt.address == address, LoginAttempt.at >= since)
    )
    wait = login_backoff_s(int(pair[0] or 0), max_failures, window_s)
    if wait and pair[1] is not None:
        wait -= (now - pair[1]).total_seconds()
    if int(by_address or 0) >= 4 * max_failures:
        oldest = db.scalar(
            select(func.min(LoginAttempt.at)).where(LoginAttempt.address == address, LoginAttempt.at >= since)
        )
        wait = max(wait, window_s - (now - oldest).total_seconds() if oldest is not None else window_s)
    if wait > 0:
        db.rollback()
        raise TooManyAttempts(wait)
    attempt = LoginAttempt(email=email, address=address, at=now)
    db.add(attempt)
    db.commit()
    return attempt.id


def login_succeeded(db: Session, email: str, address: str) -> None:
    """A right password from this address: its failures (and this attempt) are forgiven."""
    db.execute(
        delete(LoginAttempt).where(
            LoginAttempt.email == email.strip().lower(), LoginAttempt.address == address
        )
    )


def set_password(db: Session, coach: Coach, password: str, keep_token_id: int | None) -> int:
    """Change a password and end every sign-in and API token of that coach except ``keep_token_id``
    (the one that made the change, when it is the coach's own). Returns how many tokens were ended."""
    coach.password_hash = hash_password(password)
    query = delete(ApiToken).where(ApiToken.coach_id == coach.id)
    if keep_token_id is not None:
        query = query.where(ApiToken.id != keep_token_id)
    ended = db.execute(query).rowcount or 0  # type: ignore[attr-defined]  # a DELETE's result is a CursorResult (stubs say Result)
    session_info_auth_changed(db)
    return int(ended)


def session_info_auth_changed(db: Session) -> None:
    """Bulk token deletes bypass the flush hook; mark the change so every process forgets them."""
    db.info["auth_changed"] = True
