"""scene bundles uploaded through the API (scene_bundles)

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-25 13:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "scene_bundles",
        sa.Column("name", sa.String(length=100), primary_key=True),
        sa.Column("content_hash", sa.String(length=64), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("size", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("created_by", sa.String(length=100), nullable=True),
    )


def downgrade() -> None:
    op.drop_table("scene_bundles")
