"""Sign in / out, the current coach, personal API tokens, and the team's coaches (admin)."""

from __future__ import annotations

import datetime as dt

from fastapi import APIRouter, Request, Response
from sqlalchemy import select

from xcski.api.deps import (
    Admin,
    DbSession,
    Reader,
    SettingsDep,
    UnitOfWorkRoute,
)
from xcski.api.errors import ApiError, not_found
from xcski.api.schemas import (
    CoachIn,
    CoachOut,
    CoachPatch,
    LoginIn,
    LoginOut,
    MeOut,
    PasswordChange,
    TeamOut,
    TokenCreated,
    TokenIn,
    TokenOut,
)
from xcski.api.scoping import MAX_ID
from xcski.store import accounts
from xcski.store.models import ApiToken, Coach, Team

router = APIRouter(prefix="/api/v1", tags=["auth"], route_class=UnitOfWorkRoute)


def _client_address(request: Request) -> str:
    return request.client.host if request.client else "unknown"


@router.post("/auth/login", response_model=LoginOut, summary="Sign in with email and password")
def login(
    body: LoginIn,
    request: Request,
    db: DbSession,
    settings: SettingsDep,
) -> LoginOut:
    address = _client_address(request)
    try:
        accounts.begin_login_attempt(
            db, body.email, address, settings.login_max_failures, settings.login_window_s
        )
    except accounts.TooManyAttempts as exc:
        raise ApiError(
            429,
            f"too many failed sign-ins from here; wait {exc.retry_after_s:.0f} s and try again",
            headers={"Retry-After": str(max(1, int(exc.retry_after_s + 0.999)))},
        ) from None
    coach = accounts.authenticate(db, body.email, body.password)
    if coach is None:
        raise ApiError(401, "wrong email or password")  # the attempt stays recorded as a failure
    accounts.login_succeeded(db, body.email, address)
    token, secret = accounts.issue_token(
        db, coach, "session", "browser sign-in", lifetime=dt.timedelta(hours=settings.session_hours)
    )
    team = db.get(Team, coach.team_id)
    return LoginOut(
        token=secret,
        expires_at=token.expires_at,
        coach=CoachOut.model_validate(coach),
        team=TeamOut.model_validate(team),
    )


@router.post("/auth/logout", status_code=204, summary="Revoke the token used for this request")
def logout(principal: Reader, db: DbSession) -> Response:
    token = db.get(ApiToken, principal.token.id)
    if token is not None:
        db.delete(token)
    return Response(status_code=204)


@router.get("/auth/me", response_model=MeOut, summary="Who am I (coach and team)")
def me(principal: Reader, db: DbSession) -> MeOut:
    return MeOut(
        coach=CoachOut.model_validate(principal.coach),
        team=TeamOut.model_validate(db.get(Team, principal.team_id)),
    )


@router.get("/tokens", response_model=list[TokenOut], tags=["tokens"], summary="My personal API tokens")
def list_tokens(principal: Reader, db: DbSession) -> list[ApiToken]:
    return list(
        db.scalars(
            select(ApiToken)
            .where(ApiToken.coach_id == principal.coach.id, ApiToken.kind == "personal")
            .order_by(ApiToken.id)
        )
    )


@router.post(
    "/tokens",
    response_model=TokenCreated,
    status_code=201,
    tags=["tokens"],
    summary="Create a personal API token for a team tool (the secret is shown once)",
)
def create_token(
    body: TokenIn,
    principal: Reader,
    db: DbSession,
) -> TokenCreated:
    lifetime = dt.timedelta(days=body.expires_days) if body.expires_days else None
    token, secret = accounts.issue_token(db, principal.coach, "personal", body.name, lifetime)
    return TokenCreated(**TokenOut.model_validate(token).model_dump(), token=secret)


@router.delete("/tokens/{token_id}", status_code=204, tags=["tokens"], summary="Revoke a personal token")
def delete_token(
    token_id: int,
    principal: Reader,
    db: DbSession,
) -> Response:
    token = db.get(ApiToken, token_id) if 0 < token_id <= MAX_ID else None
    if token is None or token.coach_id != principal.coach.id or token.kind != "personal":
        raise not_found("token")
    db.delete(token)
    return Response(status_code=204)


@router.get("/coaches", response_model=list[CoachOut], tags=["coaches"], summary="Coaches of my team")
def list_coaches(principal: Reader, db: DbSession) -> list[Coach]:
    return list(db.scalars(select(Coach).where(Coach.team_id == principal.team_id).order_by(Coach.id)))


@router.post(
    "/coaches",
    response_model=CoachOut,
    status_code=201,
    tags=["coaches"],
    summary="Add a coach or viewer to my team (admin)",
)
def create_coach(body: CoachIn, principal: Admin, db: DbSession) -> Coach:
    # Only this team's addresses are looked at: the same answer whether or not another team has a
    # coach with this one (addresses are unique per team, models.Coach), so nobody learns that.
    mine = select(Coach).where(Coach.team_id == principal.team_id, Coach.email == body.email.strip().lower())
    if db.scalar(mine) is not None:
        raise ApiError(409, "a coach of your team already has this email")
    team = db.get(Team, principal.team_id)
    assert team is not None
    return accounts.create_coach(db, team, body.email, body.name, body.password, body.role)


@router.patch(
    "/coaches/{coach_id}",
    response_model=CoachOut,
    tags=["coaches"],
    summary="Change a coach's name, role, password or active flag (admin)",
)
def update_coach(
    coach_id: int,
    body: CoachPatch,
    principal: Admin,
    db: DbSession,
) -> Coach:
    coach = db.get(Coach, coach_id) if 0 < coach_id <= MAX_ID else None
    if coach is None or coach.team_id != principal.team_id:
        raise not_found("coach")
    if coach.id == principal.coach.id and (body.role not in (None, "admin") or body.active is False):
        raise ApiError(409, "you cannot demote or deactivate yourself; ask another admin")
    if body.name is not None:
        coach.name = body.name
    if body.role is not None:
        coach.role = body.role
    if body.active is not None:
        coach.active = body.active
    if body.password is not None:
        # Every other sign-in and token of that coach ends (an admin's own token stays if it is theirs).
        keep = principal.token.id if coach.id == principal.coach.id else None
        accounts.set_password(db, coach, body.password, keep_token_id=keep)
    return coach


@router.post(
    "/auth/password",
    status_code=204,
    summary="Change my password (ends my other sign-ins and API tokens)",
    responses={403: {"description": "the current password is wrong"}},
)
def change_password(
    body: PasswordChange,
    principal: Reader,
    db: DbSession,
) -> Response:
    coach = db.get(Coach, principal.coach.id)
    assert coach is not None
    if not accounts.verify_password(coach.password_hash, body.current_password):
        raise ApiError(403, "the current password is wrong")
    accounts.set_password(db, coach, body.new_password, keep_token_id=principal.token.id)
    return Response(status_code=204)
