"""First start: migrate, and create a first team and admin coach when there is none."""

from __future__ import annotations

import os
from dataclasses import dataclass

from sqlalchemy import func, select

from xcski.settings import Settings
from xcski.store import accounts, migrate
from xcski.store.db import session_scope
from xcski.store.models import Coach, Team
from xcski.store.passwords import password_problem


@dataclass(frozen=True)
class FirstAdmin:
    email: str
    password: str | None  # None when it came from the environment (never echoed back)


def ensure_database(settings: Settings) -> None:
    settings.ensure_dirs()
    migrate.upgrade(settings.database_url)


def ensure_first_admin(settings: Settings) -> FirstAdmin | None:
    """Create team + admin from XCSKI_ADMIN_EMAIL / XCSKI_ADMIN_PASSWORD (or a generated password)."""
    with session_scope(settings.database_url) as db:
        if (db.scalar(select(func.count()).select_from(Coach)) or 0) > 0:
            return None
        email = os.environ.get("XCSKI_ADMIN_EMAIL") or "admin@xcski.local"
        env_password = os.environ.get("XCSKI_ADMIN_PASSWORD")
        if env_password and (problem := password_problem(env_password)):
            raise SystemExit(f"XCSKI_ADMIN_PASSWORD: {problem}")  # before anything is created
        password = env_password or accounts.generate_password()
        team = db.scalar(select(Team).order_by(Team.id)) or accounts.create_team(
            db, os.environ.get("XCSKI_TEAM_NAME") or "My team"
        )
        accounts.create_coach(db, team, email, "Admin", password, role="admin")
        return FirstAdmin(email=email, password=None if env_password else password)
