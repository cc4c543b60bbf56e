"""version_soundness, action_evidence, practice_attempts: certifications of versions,
executions of learned actions, sibling goals practice tried

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-25 09:00:00
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "version_soundness",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column(
            "domain_id",
            sa.Integer(),
            sa.ForeignKey("domains.id", ondelete="CASCADE"),
            nullable=False,
        ),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("job_id", sa.String(length=36), nullable=True),
        sa.Column("report", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index(
        "ix_version_soundness_domain_number", "version_soundness", ["domain_id", "number"]
    )
    op.create_table(
        "action_evidence",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("domain", sa.String(length=100), nullable=False),
        sa.Column("action", sa.String(length=100), nullable=False),
        sa.Column("definition", sa.String(length=32), nullable=False),
        sa.Column("job_id", sa.String(length=36), nullable=True),
        sa.Column("version", sa.Integer(), nullable=True),
        sa.Column("ok", sa.Boolean(), nullable=False),
        sa.Column("goal", sa.Text(), nullable=False),
        sa.Column("step", sa.Text(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index(
        "ix_action_evidence_domain_action", "action_evidence", ["domain", "action", "definition"]
    )
    op.create_index("ix_action_evidence_job", "action_evidence", ["job_id"])
    op.create_table(
        "practice_attempts",
        sa.Column("id", sa.Integer(), primary_key=True),
        sa.Column("domain", sa.String(length=100), nullable=False),
        sa.Column("action", sa.String(length=100), nullable=False),
        sa.Column("definition", sa.String(length=32), nullable=False),
        sa.Column("goal", sa.Text(), nullable=False),
        sa.Column("ok", sa.Boolean(), nullable=False),
        sa.Column("job_id", sa.String(length=36), nullable=True),
        sa.Column("version", sa.Integer(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index(
        "ix_practice_attempts_domain_action",
        "practice_attempts",
        ["domain", "action", "definition"],
    )


def downgrade() -> None:
    op.drop_index("ix_practice_attempts_domain_action", table_name="practice_attempts")
    op.drop_table("practice_attempts")
    op.drop_index("ix_action_evidence_job", table_name="action_evidence")
    op.drop_index("ix_action_evidence_domain_action", table_name="action_evidence")
    op.drop_table("action_evidence")
    op.drop_index("ix_version_soundness_domain_number", table_name="version_soundness")
    op.drop_table("version_soundness")
