"""Teams, coaches and bearer tokens: password hashing (argon2id) and token issue/verification."""

from __future__ import annotations

import datetime as dt
import hashlib
import secrets

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import delete, func, or_, select, update
from sqlalchemy.orm import Session

from xcski.store.models import ApiToken, Coach, LoginAttempt, Team, utcnow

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
    if len(password) < 8:
        raise ValueError("password must have at least 8 characters")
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
    db: Session, coach: Coach, kind: str, name: str = "", lifetime: dt.timedelta | None = None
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


def resolve_token(db: Session, secret: str) -> tuple[ApiToken, Coach] | None:
    row = db.execute(
        select(ApiToken, Coach)
        .join(Coach, Coach.id == ApiToken.coach_id)
        .where(ApiToken.token_hash == token_digest(secret))
    ).first()
    if row is None:
        return None
    token, coach = row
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


def authenticate(db: Session, email: str, password: str) -> Coach | None:
    coach = db.scalar(select(Coach).where(Coach.email == email.strip().lower()))
    if coach is None or not coach.active:
        verify_password(_DUMMY_HASH, password)
        return None
    return coach if verify_password(coach.password_hash, password) else None


def recent_failures(db: Session, email: str, address: str, window_s: float) -> tuple[int, int]:
    since = utcnow() - dt.timedelta(seconds=window_s)
    by_email = db.scalar(
        select(func.count())
        .select_from(LoginAttempt)
        .where(LoginAttempt.email == email.strip().lower(), LoginAttempt.at >= since)
    )
    by_address = db.scalar(
        select(func.count())
        .select_from(LoginAttempt)
        .where(LoginAttempt.address == address, LoginAttempt.at >= since)
    )
    return int(by_email or 0), int(by_address or 0)


def record_failure(db: Session, email: str, address: str) -> None:
    db.add(LoginAttempt(email=email.strip().lower(), address=address))


def clear_failures(db: Session, email: str) -> None:
    db.execute(delete(LoginAttempt).where(LoginAttempt.email == email.strip().lower()))
