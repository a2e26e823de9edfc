"""Ids are never handed out twice: AUTOINCREMENT on every SQLite table

Revision ID: 0004
Revises: 0003

SQLite gives a new row max(id) + 1, so the id of the newest row, once deleted, went to the next
insert, of any team: a bookmark, a team tool or a browser tab holding /baselines/7 then reached
another team's baseline (a 404 only by luck of the team check) or the wrong athlete's. With
AUTOINCREMENT SQLite remembers the highest id ever used (table sqlite_sequence). PostgreSQL's
sequences never go back, so nothing changes there.

SQLite can add AUTOINCREMENT only by rebuilding the table; migrations/env.py runs this with foreign
keys off (a rebuild drops the old table, which would otherwise cascade to its children) and checks
them all afterwards.
"""

from __future__ import annotations

from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

# Parents before children, as the rows refer to each other.
TABLES = (
    "teams",
    "coaches",
    "api_tokens",
    "athletes",
    "training_sessions",
    "trials",
    "jobs",
    "baselines",
    "comparisons",
    "login_attempts",
)


def _rebuild(autoincrement: bool) -> None:
    if op.get_bind().dialect.name != "sqlite":
        return
    for table in TABLES:
        with op.batch_alter_table(
            table, recreate="always", table_kwargs={"sqlite_autoincrement": autoincrement}
        ):
            pass


def upgrade() -> None:
    _rebuild(True)


def downgrade() -> None:
    _rebuild(False)
