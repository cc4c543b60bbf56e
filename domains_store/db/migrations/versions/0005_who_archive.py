"""who did what (jobs.submitted_by, cancelled_by; domain_versions.made_by; domain_aliases.set_by;
domains.created_by); archived domains (domains.archived_at, archived_by)

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-25 12:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None

_WHO = {
    "jobs": ("submitted_by", "cancelled_by"),
    "domain_versions": ("made_by",),
    "domain_aliases": ("set_by",),
    "domains": ("created_by", "archived_by"),
}


def upgrade() -> None:
    for table, columns in _WHO.items():
        with op.batch_alter_table(table) as batch:
            for column in columns:
                batch.add_column(sa.Column(column, sa.String(length=100), nullable=True))
            if table == "domains":
                batch.add_column(
                    sa.Column("archived_at", sa.DateTime(timezone=True), nullable=True)
                )


def downgrade() -> None:
    for table, columns in _WHO.items():
        with op.batch_alter_table(table) as batch:
            if table == "domains":
                batch.drop_column("archived_at")
            for column in columns:
                batch.drop_column(column)
