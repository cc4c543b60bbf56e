"""Typed SQLAlchemy 2 models: domains, their immutable versions, jobs and demonstrations.

A `DomainVersion` is written once and never updated. A `Domain` row holds the head pointer
(`head_number`) and a version counter (`lock_version`, SQLAlchemy's `version_id_col`), so a head
update from a stale read fails with `StaleDataError` instead of silently overwriting; the store
then rebases (see `domains_store.db.store.commit_version`).
"""

from __future__ import annotations

import enum
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

# defined in domains_store.outcomes (which the exploration core imports too); re-exported here
from domains_store.outcomes import JobKind as JobKind
from domains_store.outcomes import JobOutcome as JobOutcome


def utcnow() -> datetime:
    return datetime.now(UTC)


class UTCDateTime(TypeDecorator[datetime]):
    """A timezone-aware timestamp on every backend: SQLite hands back naive values, which
    are UTC because that is all we write."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=UTC)
        return value


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON}  # noqa: RUF012


class JobStatus(enum.StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def terminal(self) -> bool:
        return self in (JobStatus.SUCCEEDED, JobStatus.FAILED, JobStatus.CANCELLED)


TERMINAL = (JobStatus.SUCCEEDED.value, JobStatus.FAILED.value, JobStatus.CANCELLED.value)


class Domain(Base):
    """A named, linear history of knowledge bases for one scene, with a movable head."""

    __tablename__ = "domains"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    scene: Mapped[str] = mapped_column(String(100))
    head_number: Mapped[int] = mapped_column(Integer, default=0)
    lock_version: Mapped[int] = mapped_column(Integer, nullable=False)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    #: the domain and version this one was forked from (its version 1 is that knowledge)
    forked_from: Mapped[str | None] = mapped_column(String(100), nullable=True)
    forked_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    #: who made it, and (archived) when and by whom it was archived: hidden from the list,
    #: no new jobs, every version still readable
    created_by: Mapped[str | None] = mapped_column(String(100), nullable=True)
    archived_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    archived_by: Mapped[str | None] = mapped_column(String(100), nullable=True)

    __mapper_args__ = {"version_id_col": lock_version}  # noqa: RUF012


class DomainVersion(Base):
    """One immutable knowledge base of a domain: number n has parent n-1 (none for 1)."""

    __tablename__ = "domain_versions"
    __table_args__ = (
        UniqueConstraint("domain_id", "number", name="uq_domain_versions_domain_number"),
        Index("ix_domain_versions_domain_hash", "domain_id", "content_hash"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain_id: Mapped[int] = mapped_column(ForeignKey("domains.id", ondelete="CASCADE"))
    number: Mapped[int] = mapped_column(Integer)
    parent_number: Mapped[int | None] = mapped_column(Integer, nullable=True)
    kb: Mapped[dict[str, Any]] = mapped_column(JSON)
    pddl: Mapped[str] = mapped_column(Text)
    content_hash: Mapped[str] = mapped_column(String(64))
    job_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    changes: Mapped[dict[str, Any]] = mapped_column(JSON)
    message: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    #: the user behind it: who submitted its job, or who restored it
    made_by: Mapped[str | None] = mapped_column(String(100), nullable=True)

    domain: Mapped[Domain] = relationship()


class Job(Base):
    """A goal or demonstration job; its outcome lives here, not in Redis."""

    __tablename__ = "jobs"
    __table_args__ = (
        Index("ix_jobs_status", "status"),
        Index("ix_jobs_domain_created", "domain", "created_at"),
        Index("ix_jobs_outcome", "outcome"),
    )

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    kind: Mapped[str] = mapped_column(String(20))  # a JobKind
    domain: Mapped[str] = mapped_column(String(100))
    scene: Mapped[str] = mapped_column(String(100))
    status: Mapped[str] = mapped_column(String(20), default=JobStatus.QUEUED.value)
    #: a JobOutcome once finished (None before, and for a job that crashed)
    outcome: Mapped[str | None] = mapped_column(String(30), nullable=True)
    request: Mapped[dict[str, Any]] = mapped_column(JSON)
    progress: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    base_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    result_version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    worker: Mapped[str | None] = mapped_column(String(200), nullable=True)
    rq_id: Mapped[str | None] = mapped_column(String(60), nullable=True)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    cancel_requested_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    timeout_s: Mapped[float] = mapped_column(Float, default=0.0)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    heartbeat_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    finished_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)
    #: the user who submitted it (None: the service itself, or nobody signed in), who cancelled
    submitted_by: Mapped[str | None] = mapped_column(String(100), nullable=True)
    cancelled_by: Mapped[str | None] = mapped_column(String(100), nullable=True)


class Demonstration(Base):
    """A user's demonstration: key skills with (partial) parameters, for a goal."""

    __tablename__ = "demonstrations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    job_id: Mapped[str] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), unique=True)
    domain: Mapped[str] = mapped_column(String(100))
    goal: Mapped[str] = mapped_column(Text)
    skills: Mapped[list[Any]] = mapped_column(JSON)
    parameters: Mapped[list[Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class VersionSoundness(Base):
    """A certification of one version (the `certify` job): goals sampled from its own language,
    planned by several planners, every plan executed. The version itself stays immutable; a
    version may be certified more than once (the newest report is the one shown)."""

    __tablename__ = "version_soundness"
    __table_args__ = (Index("ix_version_soundness_domain_number", "domain_id", "number"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain_id: Mapped[int] = mapped_column(ForeignKey("domains.id", ondelete="CASCADE"))
    number: Mapped[int] = mapped_column(Integer)
    job_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    #: `workers.soundness.SoundnessReport.to_json`: sampled, planned, plans, executed_ok,
    #: by_planner, failures, goals
    report: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class ActionEvidence(Base):
    """One execution of a learned action in a job: whether its steps ran and its effects
    showed (`ok`), for which goal, and why not. `definition` is the digest of the action as it
    was executed (its schema and steps), so a version's action carries the evidence of exactly
    its definition, whichever version or job it was seen in."""

    __tablename__ = "action_evidence"
    __table_args__ = (
        Index("ix_action_evidence_domain_action", "domain", "action", "definition"),
        Index("ix_action_evidence_job", "job_id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain: Mapped[str] = mapped_column(String(100))
    action: Mapped[str] = mapped_column(String(100))
    definition: Mapped[str] = mapped_column(String(32))
    job_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    #: the version the executed knowledge was (None: a candidate of the job)
    version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    ok: Mapped[bool] = mapped_column(Boolean)
    goal: Mapped[str] = mapped_column(Text, default="")
    step: Mapped[str] = mapped_column(Text, default="")
    reason: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class PracticeAttempt(Base):
    """A sibling goal a `practice` job tried for a learned action (its definition, as in
    `ActionEvidence`): reached or not. One that failed is not tried again for the same
    definition."""

    __tablename__ = "practice_attempts"
    __table_args__ = (
        Index("ix_practice_attempts_domain_action", "domain", "action", "definition"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain: Mapped[str] = mapped_column(String(100))
    action: Mapped[str] = mapped_column(String(100))
    definition: Mapped[str] = mapped_column(String(32))
    goal: Mapped[str] = mapped_column(Text)
    ok: Mapped[bool] = mapped_column(Boolean)
    job_id: Mapped[str | None] = mapped_column(String(36), nullable=True)
    version: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class DomainAlias(Base):
    """One setting of an alias: a movable, named pointer to a version of a domain
    (`production`, `lab-robot-2`). Moving it adds a row, so the newest row is where it points
    and the older ones are its history."""

    __tablename__ = "domain_aliases"
    __table_args__ = (Index("ix_domain_aliases_domain_name", "domain_id", "name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    domain_id: Mapped[int] = mapped_column(ForeignKey("domains.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(100))
    number: Mapped[int] = mapped_column(Integer)
    note: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    set_by: Mapped[str | None] = mapped_column(String(100), nullable=True)


class Webhook(Base):
    """A receiver of the service's events: HMAC-signed POSTs to `url` on the `events` it
    subscribed to (`version.created`, `alias.moved`, `job.finished`)."""

    __tablename__ = "webhooks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    url: Mapped[str] = mapped_column(Text)
    secret: Mapped[str] = mapped_column(String(200))
    events: Mapped[list[Any]] = mapped_column(JSON)
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)


class WebhookDelivery(Base):
    """One event for one webhook: its payload, and how its delivery went (`pending` until a
    2xx answer, `failed` after the last try)."""

    __tablename__ = "webhook_deliveries"
    __table_args__ = (
        Index("ix_webhook_deliveries_due", "status", "next_at"),
        Index("ix_webhook_deliveries_hook", "webhook_id", "id"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    webhook_id: Mapped[int] = mapped_column(ForeignKey("webhooks.id", ondelete="CASCADE"))
    event: Mapped[str] = mapped_column(String(40))
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    status: Mapped[str] = mapped_column(String(20), default="pending")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    last_status: Mapped[int | None] = mapped_column(Integer, nullable=True)
    last_error: Mapped[str] = mapped_column(Text, default="")
    next_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    delivered_at: Mapped[datetime | None] = mapped_column(UTCDateTime(), nullable=True)


class SceneBundle(Base):
    """A scene uploaded through the API: its bundle as a reproducible tar.gz, so that every
    worker on every machine loads the same bytes (cached locally under their hash)."""

    __tablename__ = "scene_bundles"

    name: Mapped[str] = mapped_column(String(100), primary_key=True)
    content_hash: Mapped[str] = mapped_column(String(64))
    data: Mapped[bytes] = mapped_column(LargeBinary)
    size: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UTCDateTime(), default=utcnow)
    created_by: Mapped[str | None] = mapped_column(String(100), nullable=True)
