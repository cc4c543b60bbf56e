"""Domain history operations: create, read, commit under optimistic locking, restore.

`commit_version` is the only writer of versions. It reads the head, and if the head moved past
the version the job started from, rebases the job's change onto the new head; it then inserts
version head+1 and moves the head with a version-counted UPDATE. A concurrent commit makes the
UPDATE (or the unique (domain, number) insert) fail; the transaction is rolled back and the
whole step is retried on the new head. Content equal to the head is never stored twice.
"""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select, true
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.orm.exc import StaleDataError

from domains_store.db.diff import RebaseConflict, changes, is_empty, rebase
from domains_store.db.models import Domain, DomainVersion, Job, utcnow
from domains_store.db.webhooks import emit
from domains_store.model import KnowledgeBase
from domains_store.pddl_render import render_knowledge
from domains_store.serialize import content_hash, kb_from_dict, kb_to_dict

log = logging.getLogger(__name__)

MAX_ATTEMPTS = 20


class DomainNotFound(LookupError):
    pass


class VersionNotFound(LookupError):
    pass


class HeadMoved(RuntimeError):
    """The head is no longer the version a change was made (and verified) against."""


class SceneMismatch(ValueError):
    """The domain exists for another scene."""


@dataclass(frozen=True)
class CommitResult:
    """What a commit did: `number` is the head after it; `created` is False when the content
    was already the head (nothing stored); `rebased` when the head had moved on."""

    number: int
    created: bool
    rebased: bool
    changes: dict[str, Any]


def get_domain(session: Session, name: str) -> Domain:
    d = session.scalar(select(Domain).where(Domain.name == name))
    if d is None:
        raise DomainNotFound(f"unknown domain {name!r}")
    return d


class DomainsFull(RuntimeError):
    """The store holds its maximum of domains."""


#: the PostgreSQL advisory lock that serializes the creation of domains (counted under it)
_CREATE_LOCK = 7_326_118_001


def ensure_domain(
    session: Session,
    name: str,
    scene: str,
    max_domains: int | None = None,
    created_by: str | None = None,
) -> Domain:
    """The domain `name`, created for `scene` if new (commits). SceneMismatch if it exists
    for another scene; with `max_domains`, DomainsFull if creating it would exceed that many.
    The count and the insert run under one lock (PostgreSQL: a transaction-level advisory
    lock; SQLite has one writer at a time, and its callers hold the API's write lock), so
    concurrent creations cannot both pass the count."""
    d = session.scalar(select(Domain).where(Domain.name == name))
    if d is None and max_domains is not None:
        if session.get_bind().dialect.name == "postgresql":
            session.execute(select(func.pg_advisory_xact_lock(_CREATE_LOCK)))
        d = session.scalar(select(Domain).where(Domain.name == name))
        if d is None and count_domains(session) >= max_domains:
            session.rollback()
            raise DomainsFull(f"the service holds its maximum of {max_domains} domains")
    if d is None:
        d = Domain(name=name, scene=scene, head_number=0, created_by=created_by)
        session.add(d)
        try:
            session.commit()
        except IntegrityError:
            session.rollback()
            d = get_domain(session, name)
    if d.scene != scene:
        raise SceneMismatch(f"domain {name!r} belongs to scene {d.scene!r}, not {scene!r}")
    return d


def count_domains(session: Session, archived: bool = False) -> int:
    """How many domains there are (archived ones too with `archived`; the quota counts the
    others)."""
    query = select(func.count()).select_from(Domain)
    if not archived:
        query = query.where(Domain.archived_at.is_(None))
    return int(session.scalar(query) or 0)


def domains_with_counts(
    session: Session, offset: int = 0, limit: int = 50, archived: bool = False
) -> list[tuple[Domain, int]]:
    """The domains by name, `limit` from `offset` on, each with its number of versions
    (archived ones only with `archived`)."""
    counts = (
        select(DomainVersion.domain_id, func.count().label("n"))
        .group_by(DomainVersion.domain_id)
        .subquery()
    )
    rows = session.execute(
        select(Domain, func.coalesce(counts.c.n, 0))
        .outerjoin(counts, counts.c.domain_id == Domain.id)
        .where(true() if archived else Domain.archived_at.is_(None))
        .order_by(Domain.name)
        .offset(offset)
        .limit(limit)
    ).all()
    return [(d, int(n)) for d, n in rows]


def domains_stamp(session: Session) -> tuple[object, ...]:
    """What changes whenever the list of domains would: how many, the newest id, the latest
    change (a head moved, a rename, an archive) and the sum of heads (one small query)."""
    row = session.execute(
        select(
            func.count(),
            func.max(Domain.id),
            func.max(Domain.updated_at),
            func.sum(Domain.head_number),
        )
    ).one()
    return tuple(row)


def find_jobs(
    session: Session,
    *,
    status: str | None = None,
    outcome: str | None = None,
    domain: str | None = None,
    kind: str | None = None,
    offset: int = 0,
    limit: int = 50,
) -> tuple[list[Job], int]:
    """The jobs that match every filter given, newest first, `limit` from `offset` on, and how
    many match in all."""
    q = select(Job)
    for column, value in (
        (Job.status, status),
        (Job.outcome, outcome),
        (Job.domain, domain),
        (Job.kind, kind),
    ):
        if value is not None:
            q = q.where(column == value)
    total = int(session.scalar(select(func.count()).select_from(q.subquery())) or 0)
    rows = session.scalars(q.order_by(Job.created_at.desc()).offset(offset).limit(limit)).all()
    return list(rows), total


def get_version(session: Session, domain: Domain, number: int) -> DomainVersion:
    v = session.scalar(
        select(DomainVersion).where(
            DomainVersion.domain_id == domain.id, DomainVersion.number == number
        )
    )
    if v is None:
        raise VersionNotFound(f"domain {domain.name!r} has no version {number}")
    return v


def head_version(session: Session, domain: Domain) -> DomainVersion | None:
    return None if domain.head_number == 0 else get_version(session, domain, domain.head_number)


def load_kb(version: DomainVersion) -> KnowledgeBase:
    return kb_from_dict(version.kb)


def count_versions(session: Session, domain: Domain) -> int:
    n = session.scalar(
        select(func.count()).select_from(DomainVersion).where(DomainVersion.domain_id == domain.id)
    )
    return int(n or 0)


def list_versions(
    session: Session,
    domain: Domain | int,
    *,
    offset: int = 0,
    limit: int = 50,
    newest_first: bool = True,
    up_to: int | None = None,
) -> list[tuple[int, int | None, str, str | None, str, Any, str | None]]:
    """(number, parent, hash, job, message, created_at, made_by) rows, without the heavy
    columns, of
    `domain` (or its id); only versions up to number `up_to` when it is given."""
    domain_id = domain if isinstance(domain, int) else domain.id
    order = DomainVersion.number.desc() if newest_first else DomainVersion.number.asc()
    query = select(
        DomainVersion.number,
        DomainVersion.parent_number,
        DomainVersion.content_hash,
        DomainVersion.job_id,
        DomainVersion.message,
        DomainVersion.created_at,
        DomainVersion.made_by,
    ).where(DomainVersion.domain_id == domain_id)
    if up_to is not None:
        query = query.where(DomainVersion.number <= up_to)
    rows = session.execute(query.order_by(order).offset(offset).limit(limit)).all()
    return [tuple(r) for r in rows]  # type: ignore[misc]


def commit_version(
    sessions: sessionmaker[Session],
    domain_name: str,
    kb: KnowledgeBase,
    *,
    base_number: int | None,
    job_id: str | None = None,
    message: str = "",
    on_commit: Callable[[Session, CommitResult], None] | None = None,
    rebase: bool = True,
    made_by: str | None = None,
) -> CommitResult:
    """Store `kb`, derived from version `base_number` (None: from nothing), as the new head.

    If the head is no longer `base_number`, the change base -> kb is re-applied to the head
    (with `rebase`), or HeadMoved is raised (without: the caller re-verifies a merge itself).
    If the result equals the head's content, nothing is stored. Raises RebaseConflict if the
    change cannot be re-applied, DomainNotFound for an unknown domain. `on_commit` runs in the
    same transaction just before it commits (the job row is updated atomically with the head).
    `made_by` names the user behind it (default: whoever submitted job `job_id`)."""
    for attempt in range(MAX_ATTEMPTS):
        with sessions() as session:
            try:
                return _commit_once(
                    session,
                    domain_name,
                    kb,
                    base_number,
                    job_id,
                    message,
                    on_commit,
                    rebase,
                    made_by,
                )
            except (StaleDataError, IntegrityError, OperationalError) as exc:
                session.rollback()
                if isinstance(exc, OperationalError) and "lock" not in str(exc).lower():
                    raise
                log.info("commit on %s raced (attempt %d): %s", domain_name, attempt + 1, exc)
                time.sleep(random.uniform(0.005, 0.05) * (attempt + 1))
    raise RuntimeError(f"could not commit to domain {domain_name!r} after {MAX_ATTEMPTS} tries")


def _commit_once(
    session: Session,
    domain_name: str,
    kb: KnowledgeBase,
    base_number: int | None,
    job_id: str | None,
    message: str,
    on_commit: Callable[[Session, CommitResult], None] | None,
    allow_rebase: bool = True,
    made_by: str | None = None,
) -> CommitResult:
    domain = get_domain(session, domain_name)
    if made_by is None and job_id is not None:
        made_by = session.scalar(select(Job.submitted_by).where(Job.id == job_id))
    head = head_version(session, domain)
    head_kb = load_kb(head) if head is not None else None
    rebased = False
    target = kb
    base_kb: KnowledgeBase | None = None
    if base_number:
        base_kb = load_kb(get_version(session, domain, base_number))
    if head is not None and (base_number or 0) != head.number:
        if not allow_rebase:
            raise HeadMoved(f"domain {domain_name!r} is at version {head.number} now")
        if base_kb is None:
            # Derived from nothing while a history exists: re-apply it as a change of the head.
            base_kb = head_kb
        assert head_kb is not None and base_kb is not None
        target = rebase(base_kb, head_kb, kb)
        rebased = True
    digest = content_hash(target)
    ch = changes(head_kb, target)
    if head is not None and (head.content_hash == digest or is_empty(ch)):
        same = CommitResult(head.number, False, rebased, {"summary": []})
        if on_commit is not None:
            on_commit(session, same)
            session.commit()
        return same
    number = domain.head_number + 1
    session.add(
        DomainVersion(
            domain_id=domain.id,
            number=number,
            parent_number=head.number if head is not None else None,
            kb=kb_to_dict(target),
            pddl=render_knowledge(target),
            content_hash=digest,
            job_id=job_id,
            changes=ch,
            message=(f"{message} (rebased)".strip() if rebased else message),
            made_by=made_by,
        )
    )
    domain.head_number = number
    domain.updated_at = utcnow()
    session.flush()  # the version-counted UPDATE: StaleDataError if another commit won
    emit(
        session,
        "version.created",
        {
            "domain": domain_name,
            "version": number,
            "parent": head.number if head is not None else None,
            "job_id": job_id,
            "message": message,
            "changes": ch.get("summary", []),
            "by": made_by,
        },
    )
    result = CommitResult(number, True, rebased, ch)
    if on_commit is not None:
        on_commit(session, result)
    session.commit()
    return result


def restore_version(
    sessions: sessionmaker[Session],
    domain_name: str,
    number: int,
    job_id: str | None = None,
    made_by: str | None = None,
) -> CommitResult:
    """A new head equal to version `number` (nothing stored if it already is the head);
    `made_by`: who restored it."""
    with sessions() as session:
        domain = get_domain(session, domain_name)
        kb = load_kb(get_version(session, domain, number))
    for _ in range(MAX_ATTEMPTS):
        with sessions() as session:
            try:
                domain = get_domain(session, domain_name)
                head = head_version(session, domain)
                assert head is not None
                digest = content_hash(kb)
                if head.content_hash == digest:
                    return CommitResult(head.number, False, False, {"summary": []})
                ch = changes(load_kb(head), kb)
                new = domain.head_number + 1
                session.add(
                    DomainVersion(
                        domain_id=domain.id,
                        number=new,
                        parent_number=head.number,
                        kb=kb_to_dict(kb),
                        pddl=render_knowledge(kb),
                        content_hash=digest,
                        job_id=job_id,
                        changes=ch,
                        message=f"restored version {number}",
                        made_by=made_by,
                    )
                )
                domain.head_number = new
                domain.updated_at = utcnow()
                session.flush()
                emit(
                    session,
                    "version.created",
                    {
                        "domain": domain_name,
                        "version": new,
                        "parent": head.number,
                        "job_id": job_id,
                        "message": f"restored version {number}",
                        "changes": ch.get("summary", []),
                        "by": made_by,
                    },
                )
                session.commit()
                return CommitResult(new, True, False, ch)
            except (StaleDataError, IntegrityError):
                session.rollback()
                time.sleep(random.uniform(0.005, 0.05))
    raise RuntimeError(f"could not restore on domain {domain_name!r}")


__all__ = [
    "CommitResult",
    "DomainNotFound",
    "HeadMoved",
    "RebaseConflict",
    "SceneMismatch",
    "VersionNotFound",
    "commit_version",
    "count_versions",
    "ensure_domain",
    "get_domain",
    "get_version",
    "head_version",
    "list_versions",
    "load_kb",
    "restore_version",
]
