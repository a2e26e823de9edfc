"""Request dependencies: database session, the authenticated principal, role checks."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from xcski.api.errors import ApiError
from xcski.settings import Settings
from xcski.store.accounts import resolve_token
from xcski.store.db import get_sessionmaker
from xcski.store.models import ApiToken, Coach


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_db(request: Request) -> Iterator[Session]:
    db = get_sessionmaker(request.app.state.settings.database_url)()
    try:
        yield db
        db.commit()
    except BaseException:
        db.rollback()
        raise
    finally:
        db.close()


@dataclass(frozen=True)
class Principal:
    coach: Coach
    token: ApiToken

    @property
    def team_id(self) -> int:
        return self.coach.team_id

    @property
    def role(self) -> str:
        return self.coach.role

    @property
    def can_write(self) -> bool:
        return self.coach.role in ("admin", "coach")


def _bearer(request: Request) -> str:
    header = request.headers.get("authorization", "")
    scheme, _, secret = header.partition(" ")
    if scheme.lower() != "bearer" or not secret.strip():
        raise ApiError(
            401, "sign in first: send 'Authorization: Bearer <token>'", headers={"WWW-Authenticate": "Bearer"}
        )
    return secret.strip()


def current_principal(request: Request, db: Session = Depends(get_db, scope="function")) -> Principal:
    found = resolve_token(db, _bearer(request))
    if found is None:
        raise ApiError(
            401,
            "the token is unknown, expired or revoked; sign in again",
            headers={"WWW-Authenticate": "Bearer"},
        )
    token, coach = found
    request.state.coach_id = coach.id
    return Principal(coach=coach, token=token)


def writer(principal: Principal = Depends(current_principal)) -> Principal:
    if not principal.can_write:
        raise ApiError(403, "viewer accounts can look but not change anything")
    return principal


def admin(principal: Principal = Depends(current_principal)) -> Principal:
    if principal.role != "admin":
        raise ApiError(403, "only a team admin can manage coaches")
    return principal
