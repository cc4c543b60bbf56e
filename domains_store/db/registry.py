"""Registry features over the version history: aliases (movable names of versions, with their
history) and forks (a new domain from any version of another, its lineage kept)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db.models import Domain, DomainAlias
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


@dataclass(frozen=True)
class AliasSetting:
    """Where an alias pointed from `at` on."""

    name: str
    number: int
    note: str
    at: datetime


def set_alias(session: Session, domain: Domain, name: str, number: int, note: str = "") -> bool:
    """Point alias `name` of `domain` at version `number` (VersionNotFound if it has none);
    False if it pointed there already (nothing recorded). The caller commits."""
    get_version(session, domain, number)
    current = alias_history(session, domain, name, limit=1)
    if current and current[0].number == number:
        return False
    session.add(DomainAlias(domain_id=domain.id, name=name, number=number, note=note))
    emit(
        session,
        "alias.moved",
        {
            "domain": domain.name,
            "alias": name,
            "version": number,
            "from": current[0].number if current else None,
            "note": note,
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
    return [AliasSetting(r.name, r.number, r.note, r.created_at) for r in rows]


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
    return [AliasSetting(r.name, r.number, r.note, r.created_at) for r in rows]


def fork_domain(
    sessions: sessionmaker[Session],
    source: str,
    number: int,
    name: str,
    max_domains: int | None = None,
) -> Domain:
    """A new domain `name` of the same scene whose version 1 is version `number` of `source`,
    with that lineage recorded (DomainNotFound, VersionNotFound, DomainsFull; a domain of that
    name that exists is a ValueError)."""
    with sessions() as s:
        origin = get_domain(s, source)
        kb = load_kb(get_version(s, origin, number))
        scene = origin.scene
        if s.scalar(select(Domain.id).where(Domain.name == name)) is not None:
            raise ValueError(f"domain {name!r} already exists")
        domain = ensure_domain(s, name, scene, max_domains=max_domains)
        domain.forked_from, domain.forked_version = origin.name, number
        s.commit()
    commit_version(
        sessions, name, kb, base_number=None, message=f"forked from {source} version {number}"
    )
    with sessions() as s:
        return get_domain(s, name)
