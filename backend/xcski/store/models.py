"""SQLAlchemy 2 typed models (DESIGN.md, data model).

Every row that belongs to a team carries ``team_id`` (directly or through its athlete) so each query
can be scoped to the caller's team; another team's object must look exactly like a missing one.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    Date,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
    false,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.UTC).replace(tzinfo=None)


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}


# SQLite hands a deleted row's id to the next insert unless the table is AUTOINCREMENT, and then a
# URL that named one team's object names another's (migration 0004). PostgreSQL ignores the option:
# its sequences never go back.
NEVER_REUSE_IDS = {"sqlite_autoincrement": True}


class Team(Base):
    __tablename__ = "teams"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class Coach(Base):
    __tablename__ = "coaches"
    # An address is unique within a team, not across teams: a server-wide rule made adding a coach
    # answer 409 for an address of another team, which told any admin who has an account elsewhere.
    # Signing in tries the accounts with that address (store.accounts.authenticate).
    __table_args__ = (UniqueConstraint("team_id", "email", name="uq_coach_team_email"), NEVER_REUSE_IDS)
    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    email: Mapped[str] = mapped_column(String(320), index=True)
    name: Mapped[str] = mapped_column(String(200))
    password_hash: Mapped[str] = mapped_column(String(200))
    role: Mapped[str] = mapped_column(String(20), default="coach")  # admin | coach | viewer
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    team: Mapped[Team] = relationship()


class ApiToken(Base):
    """Bearer tokens: login sessions (``kind='session'``) and personal tokens for team tools."""

    __tablename__ = "api_tokens"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    coach_id: Mapped[int] = mapped_column(ForeignKey("coaches.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(20), default="personal")
    name: Mapped[str] = mapped_column(String(200), default="")
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)  # sha256 hex of the secret
    prefix: Mapped[str] = mapped_column(String(12))  # shown in listings so a coach can tell tokens apart
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    expires_at: Mapped[dt.datetime | None] = mapped_column(DateTime, nullable=True)
    last_used_at: Mapped[dt.datetime | None] = mapped_column(DateTime, nullable=True)
    coach: Mapped[Coach] = relationship()


class Athlete(Base):
    __tablename__ = "athletes"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200))
    sex: Mapped[str | None] = mapped_column(String(10), nullable=True)
    birth_year: Mapped[int | None] = mapped_column(Integer, nullable=True)
    height_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    mass_kg: Mapped[float | None] = mapped_column(Float, nullable=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    # Hidden from the roster (left the team, injured for the season), everything kept (0006).
    archived: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    sessions: Mapped[list[TrainingSession]] = relationship(
        back_populates="athlete", cascade="all, delete-orphan", passive_deletes=True
    )


class TrainingSession(Base):
    __tablename__ = "training_sessions"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    athlete_id: Mapped[int] = mapped_column(ForeignKey("athletes.id", ondelete="CASCADE"), index=True)
    date: Mapped[dt.date] = mapped_column(Date, index=True)
    place: Mapped[str] = mapped_column(String(200), default="")
    technique: Mapped[str] = mapped_column(String(50), default="skating")
    snow_temperature_c: Mapped[float | None] = mapped_column(Float, nullable=True)
    air_temperature_c: Mapped[float | None] = mapped_column(Float, nullable=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    athlete: Mapped[Athlete] = relationship(back_populates="sessions")
    trials: Mapped[list[Trial]] = relationship(
        back_populates="session", cascade="all, delete-orphan", passive_deletes=True
    )


class Trial(Base):
    """One uploaded recording; the bytes live content-addressed under uploads/ (storage_key)."""

    __tablename__ = "trials"
    __table_args__ = (UniqueConstraint("session_id", "sha256", name="uq_trial_session_sha"), NEVER_REUSE_IDS)
    id: Mapped[int] = mapped_column(primary_key=True)
    session_id: Mapped[int] = mapped_column(
        ForeignKey("training_sessions.id", ondelete="CASCADE"), index=True
    )
    kind: Mapped[str] = mapped_column(String(30))
    original_name: Mapped[str] = mapped_column(String(500))
    sha256: Mapped[str] = mapped_column(String(64), index=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    meta: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    storage_key: Mapped[str] = mapped_column(String(200))
    label: Mapped[str] = mapped_column(String(200), default="")
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    session: Mapped[TrainingSession] = relationship(back_populates="trials")


class Job(Base):
    __tablename__ = "jobs"
    __table_args__ = (Index("ix_jobs_status_id", "status", "id"), NEVER_REUSE_IDS)
    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"), index=True)
    created_by: Mapped[int | None] = mapped_column(
        ForeignKey("coaches.id", ondelete="SET NULL"), nullable=True
    )
    kind: Mapped[str] = mapped_column(String(30))
    params: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    trial_ids: Mapped[list[Any]] = mapped_column(JSON, default=list)
    # queued | running | succeeded | failed | cancelled
    status: Mapped[str] = mapped_column(String(20), default="queued", index=True)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    stage: Mapped[str] = mapped_column(String(200), default="queued")
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    log: Mapped[str] = mapped_column(Text, default="")
    # Runs that count against jobs.queue.MAX_ATTEMPTS: the present or last run plus every earlier
    # one that died (worker killed, out of memory, heartbeat silent). A run given back unfinished
    # (the server was stopped, the executor refused the submit) does not count.
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    # Number of the latest run, one more at every claim and never given back: a run writes only
    # while the row still carries its number (jobs.runner, run ownership) and names its result file
    # after it, so a run that outlived its dispatcher cannot overwrite a newer one.
    run_number: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    worker: Mapped[str | None] = mapped_column(String(200), nullable=True)
    retry_of: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    # The session and athlete the job was started for (set at submit, migration 0006), so a session
    # lists its analyses that read no recording too. Not foreign keys (see the migration): the
    # delete services (store.removal) delete them with their session or athlete.
    session_id: Mapped[int | None] = mapped_column(Integer, nullable=True, index=True)
    athlete_id: Mapped[int | None] = mapped_column(Integer, nullable=True, index=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)
    started_at: Mapped[dt.datetime | None] = mapped_column(DateTime, nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(DateTime, nullable=True)
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(DateTime, nullable=True)
    result_summary: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    result_artifact: Mapped[str | None] = mapped_column(String(300), nullable=True)


class Baseline(Base):
    __tablename__ = "baselines"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    athlete_id: Mapped[int] = mapped_column(ForeignKey("athletes.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    signal: Mapped[str] = mapped_column(String(100))
    member_trial_ids: Mapped[list[Any]] = mapped_column(JSON, default=list)
    template: Mapped[list[Any]] = mapped_column(JSON, default=list)
    envelope: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # mean, sd, member features
    data: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)  # full engine Baseline.to_dict()
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class Comparison(Base):
    __tablename__ = "comparisons"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    baseline_id: Mapped[int] = mapped_column(ForeignKey("baselines.id", ondelete="CASCADE"), index=True)
    distance: Mapped[float] = mapped_column(Float)
    aligned: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    feature_deltas: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    data: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow)


class LoginAttempt(Base):
    """Failed logins, kept in the database so the rate limit holds across server restarts."""

    __tablename__ = "login_attempts"
    __table_args__ = NEVER_REUSE_IDS
    id: Mapped[int] = mapped_column(primary_key=True)
    email: Mapped[str] = mapped_column(String(320), index=True)
    address: Mapped[str] = mapped_column(String(100), index=True)
    at: Mapped[dt.datetime] = mapped_column(DateTime, default=utcnow, index=True)
