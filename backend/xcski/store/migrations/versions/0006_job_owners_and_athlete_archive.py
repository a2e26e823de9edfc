"""Jobs know their session and athlete (a session lists every analysis started on it); athletes
can be archived

Revision ID: 0006
Revises: 0005

Before, a session page found its jobs through their recordings, so a job that read none (a
simulation of the thesis's reference stroke) was listed nowhere, and an athlete page could not list
its analyses. ``session_id`` and ``athlete_id`` are set when a job is submitted; existing jobs get
them from their recordings (the one session, and the one athlete, all of them belong to).

Plain indexed integers, not foreign keys: SQLite cannot drop a column that takes part in a foreign
key (the downgrade), and the delete services (store.removal) delete a session's or an athlete's jobs
themselves. Ids are never reused (0004), so an id left behind can never name another row.

``athletes.archived``: an athlete who left the team is hidden from the roster with every session
and result kept, and can be brought back (deleting is the other choice).
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.add_column("athletes", sa.Column("archived", sa.Boolean(), server_default=sa.false(), nullable=False))
    op.add_column("jobs", sa.Column("session_id", sa.Integer(), nullable=True))
    op.add_column("jobs", sa.Column("athlete_id", sa.Integer(), nullable=True))
    op.create_index("ix_jobs_session_id", "jobs", ["session_id"])
    op.create_index("ix_jobs_athlete_id", "jobs", ["athlete_id"])
    bind = op.get_bind()
    owner = {
        int(trial): (int(session), int(athlete))
        for trial, session, athlete in bind.execute(
            sa.text(
                "SELECT trials.id, trials.session_id, training_sessions.athlete_id FROM trials "
                "JOIN training_sessions ON training_sessions.id = trials.session_id"
            )
        )
    }
    jobs = sa.table(
        "jobs",
        sa.column("id"),
        sa.column("trial_ids", sa.JSON),
        sa.column("session_id"),
        sa.column("athlete_id"),
    )
    for job_id, trial_ids in bind.execute(sa.select(jobs.c.id, jobs.c.trial_ids)).all():
        found = [owner[int(t)] for t in trial_ids or [] if int(t) in owner]
        if not found:
            continue
        sessions, athletes = {s for s, _ in found}, {a for _, a in found}
        bind.execute(
            jobs.update()
            .where(jobs.c.id == job_id)
            .values(
                session_id=sessions.pop() if len(sessions) == 1 else None,
                athlete_id=athletes.pop() if len(athletes) == 1 else None,
            )
        )


def downgrade() -> None:
    op.drop_index("ix_jobs_athlete_id", table_name="jobs")
    op.drop_index("ix_jobs_session_id", table_name="jobs")
    op.drop_column("jobs", "athlete_id")
    op.drop_column("jobs", "session_id")
    op.drop_column("athletes", "archived")
