"""A coach's email is unique within a team, not across the server

Revision ID: 0005
Revises: 0004

With one address per server, an admin adding a coach got 409 for an address used in another team,
and so learnt who has an account elsewhere. Now each team has its own addresses; signing in tries
the accounts with the address and takes the one whose password matches.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None


def _coaches(unique: sa.UniqueConstraint, *indexes: sa.Index) -> sa.Table:
    """The table as it is to be (SQLite's rebuild copies into it; its old UNIQUE has no name to drop)."""
    return sa.Table(
        "coaches",
        sa.MetaData(),
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("team_id", sa.Integer(), nullable=False),
        sa.Column("email", sa.String(length=320), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("password_hash", sa.String(length=200), nullable=False),
        sa.Column("role", sa.String(length=20), nullable=False),
        sa.Column("active", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["team_id"], ["teams.id"], ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("id"),
        unique,
        sa.Index("ix_coaches_team_id", "team_id"),
        *indexes,
        sqlite_autoincrement=True,
    )


def upgrade() -> None:
    if op.get_bind().dialect.name == "sqlite":
        table = _coaches(
            sa.UniqueConstraint("team_id", "email", name="uq_coach_team_email"),
            sa.Index("ix_coaches_email", "email"),
        )
        with op.batch_alter_table("coaches", recreate="always", copy_from=table):
            pass
        return
    op.drop_constraint("coaches_email_key", "coaches", type_="unique")
    op.create_unique_constraint("uq_coach_team_email", "coaches", ["team_id", "email"])
    op.create_index("ix_coaches_email", "coaches", ["email"], unique=False)


def downgrade() -> None:
    # Fails, as it must, while two teams have a coach with the same address.
    if op.get_bind().dialect.name == "sqlite":
        table = _coaches(sa.UniqueConstraint("email"))
        with op.batch_alter_table("coaches", recreate="always", copy_from=table):
            pass
        return
    op.drop_index("ix_coaches_email", table_name="coaches")
    op.drop_constraint("uq_coach_team_email", "coaches", type_="unique")
    op.create_unique_constraint("coaches_email_key", "coaches", ["email"])
