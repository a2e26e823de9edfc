"""Job run numbers: run ownership and result-file names no longer ride on the attempt count

Revision ID: 0003
Revises: 0002

Before, ``attempts`` both counted runs against MAX_ATTEMPTS and told a run whether it still owned
the job, so a run given back without counting (a server stop) could not be told from the next one.
``run_number`` goes up at every claim and is never given back.
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    # The server default fills the existing rows (and any a not yet upgraded host inserts).
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("run_number", sa.Integer(), server_default="0", nullable=False))
    # Until now every claim added one attempt and result files were named {job}-{attempt}.npz: the
    # runs so far are numbered 1..attempts, so the next claim (attempts + 1) names a new file.
    op.execute(sa.text("UPDATE jobs SET run_number = attempts"))


def downgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.drop_column("run_number")
