"""jobs.outcome: what a finished job achieved

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15 19:30:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("outcome", sa.String(length=30), nullable=True))
        batch.create_index("ix_jobs_outcome", ["outcome"])


def downgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_index("ix_jobs_outcome")
        batch.drop_column("outcome")
