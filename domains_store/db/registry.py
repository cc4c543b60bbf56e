"""Registry features over the version history: aliases (movable names of versions, with their
history), forks (a new domain from any version of another, its lineage kept), and archiving and
renaming a domain."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db import lifecycle
from domains_store.db.models import (
    TERMINAL,
    ActionEvidence,
    Demonstration,
    Domain,
    DomainAlias,
    Job,
    PracticeAttempt,
    utcnow,
)
from domains_store.db.store import (
    commit_version,
    ensure_domain,
    get_domain,
    get_version,
    load_kb,
)
from domains_store.db.webhooks import emit


class AliasNotFound(LookupError):
    pass


class DomainBusy(RuntimeError):
    """The domain has jobs queued or running (the message says how many)."""


@dataclass(frozen=True)
class AliasSetting:
    """Where an alias pointed from `at` on."""

    name: str
    number: int
    note: str
    at: datetime
    by: str | None = None


def set_alias(
    session: Session,
    domain: Domain,
    name: str,
    number: int,
    note: str = "",
    set_by: str | None = None,
) -> bool:
    """Point alias `name` of `domain` at version `number` (VersionNotFound if it has none),
    `set_by` a user; False if it pointed there already (nothing recorded). The caller
    commits."""
    get_version(session, domain, number)
    current = alias_history(session, domain, name, limit=1)
    if current and current[0].number == number:
        return False
    session.add(
        DomainAlias(domain_id=domain.id, name=name, number=number, note=note, set_by=set_by)
    )
    emit(
        session,
        "alias.moved",
        {
            "domain": domain.name,
            "alias": name,
            "version": number,
            "from": current[0].number if current else None,
            "note": note,
            "by": set_by,
        },
    )
    return True


def alias_history(
    session: Session, domain: Domain, name: str, limit: int = 100
) -> list[AliasSetting]:
    """Alias `name`'s settings, newest first (empty if it was never set)."""
    rows = session.scalars(
        select(DomainAlias)
        .where(DomainAlias.domain_id == domain.id, DomainAlias.name == name)
        .order_by(DomainAlias.id.desc())
        .limit(limit)
    ).all()
    return [AliasSetting(r.name, r.number, r.note, r.created_at, r.set_by) for r in rows]


def resolve_alias(session: Session, domain: Domain, name: str) -> int:
    """The version alias `name` points at now; AliasNotFound if it was never set."""
    history = alias_history(session, domain, name, limit=1)
    if not history:
        raise AliasNotFound(f"domain {domain.name!r} has no alias {name!r}")
    return history[0].number


def aliases(session: Session, domain: Domain) -> list[AliasSetting]:
    """Every alias of `domain` where it points now, by name."""
    newest = (
        select(func.max(DomainAlias.id))
        .where(DomainAlias.domain_id == domain.id)
        .group_by(DomainAlias.name)
        .scalar_subquery()
    )
    rows = session.scalars(
        select(DomainAlias).where(DomainAlias.id.in_(newest)).order_by(DomainAlias.name)
    ).all()
    return [AliasSetting(r.name, r.number, r.note, r.created_at, r.set_by) for r in rows]


def fork_domain(
    sessions: sessionmaker[Session],
    source: str,
    number: int,
    name: str,
    max_domains: int | None = None,
    by: str | None = None,
) -> Domain:
    """A new domain `name` of the same scene whose version 1 is version `number` of `source`,
    with that lineage recorded, made `by` a user (DomainNotFound, VersionNotFound, DomainsFull;
    a domain of that name that exists is a ValueError)."""
    with sessions() as s:
        origin = get_domain(s, source)
        kb = load_kb(get_version(s, origin, number))
        scene = origin.scene
        if s.scalar(select(Domain.id).where(Domain.name == name)) is not None:
            raise ValueError(f"domain {name!r} already exists")
        domain = ensure_domain(s, name, scene, max_domains=max_domains, created_by=by)
        domain.forked_from, domain.forked_version = origin.name, number
        s.commit()
    commit_version(
        sessions,
        name,
        kb,
        base_number=None,
        message=f"forked from {source} version {number}",
        made_by=by,
    )
    with sessions() as s:
        return get_domain(s, name)


def active_jobs(session: Session, domain: Domain) -> int:
    """How many jobs of `domain` are queued or running."""
    query = select(func.count()).where(Job.domain == domain.name, Job.status.not_in(TERMINAL))
    return int(session.scalar(query) or 0)


def archive_domain(session: Session, domain: Domain, by: str | None = None) -> bool:
    """Archive `domain`: listed no more, it takes no new jobs, every version stays readable.
    DomainBusy while it has jobs queued or running; False if it was archived already. The
    caller commits."""
    if domain.archived_at is not None:
        return False
    busy = active_jobs(session, domain)
    if busy:
        raise DomainBusy(f"domain {domain.name!r} has {busy} jobs queued or running")
    domain.archived_at, domain.archived_by = utcnow(), by
    domain.updated_at = domain.archived_at  # the domains list changed (its cache's key)
    emit(session, "domain.archived", {"domain": domain.name, "by": by})
    return True


def rename_domain(session: Session, domain: Domain, new_name: str, by: str | None = None) -> None:
    """Give `domain` the name `new_name`, and with it every record that names it (jobs,
    demonstrations, evidence, practice, forks' lineage). ValueError if the name is taken;
    DomainBusy while it has jobs queued or running (a worker would commit to the old name).
    Versions keep their PDDL as it was stored. The caller commits."""
    if session.scalar(select(Domain.id).where(Domain.name == new_name)) is not None:
        raise ValueError(f"domain {new_name!r} already exists")
    busy = active_jobs(session, domain)
    if busy:
        raise DomainBusy(f"domain {domain.name!r} has {busy} jobs queued or running")
    old = domain.name
    lifecycle.follow_renamed_domain(session, old, new_name)
    for model in (Demonstration, ActionEvidence, PracticeAttempt):
        session.execute(update(model).where(model.domain == old).values(domain=new_name))
    session.execute(update(Domain).where(Domain.forked_from == old).values(forked_from=new_name))
    domain.name = new_name
    domain.updated_at = utcnow()
    emit(session, "domain.renamed", {"domain": new_name, "from": old, "by": by})
