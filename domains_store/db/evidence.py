"""What the service knows of its versions beyond their content: soundness reports (the
`certify` job) and the evidence of learned actions (their executions in jobs)."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from domains_store.db.models import ActionEvidence, Domain, VersionSoundness
from domains_store.model import Domain as PDDLDomain

#: executions listed per action at most (the counts cover them all)
EVIDENCE_LISTED = 20


def action_definition(domain: PDDLDomain, name: str) -> str:
    """The digest of action `name` as `domain` defines it: its schema and, for a meta-action,
    its steps (recursively). Evidence is kept per definition, so a changed action starts with
    none."""
    seen: list[str] = []
    todo = [name]
    parts: list[object] = []
    while todo:
        n = todo.pop()
        if n in seen or not domain.has_action(n):
            continue
        seen.append(n)
        meta = domain.meta_action(n)
        parts.append((n, domain.action(n), meta))
        if meta is not None:
            todo.extend(s.action for s in meta.steps)
    return hashlib.sha256(repr(parts).encode()).hexdigest()[:32]


def add_soundness(
    session: Session, domain: Domain, number: int, job_id: str | None, report: dict[str, Any]
) -> VersionSoundness:
    """Store a certification of version `number` (the caller commits)."""
    row = VersionSoundness(domain_id=domain.id, number=number, job_id=job_id, report=report)
    session.add(row)
    return row


def soundness_of(
    session: Session, domain_id: int, numbers: Iterable[int]
) -> dict[int, VersionSoundness]:
    """The newest certification of each of `numbers` that has one."""
    wanted = sorted(set(numbers))
    if not wanted:
        return {}
    newest = (
        select(VersionSoundness.number, func.max(VersionSoundness.id).label("id"))
        .where(VersionSoundness.domain_id == domain_id, VersionSoundness.number.in_(wanted))
        .group_by(VersionSoundness.number)
        .subquery()
    )
    rows = session.scalars(
        select(VersionSoundness).join(newest, VersionSoundness.id == newest.c.id)
    ).all()
    return {r.number: r for r in rows}


@dataclass(frozen=True)
class Execution:
    """One execution of a learned action, as a job saw it."""

    action: str
    definition: str
    ok: bool
    goal: str = ""
    step: str = ""
    reason: str = ""
    version: int | None = None


def add_evidence(
    session: Session, domain: str, job_id: str | None, executions: Sequence[Execution]
) -> None:
    """Store what job `job_id` saw of the learned actions of `domain` (the caller commits)."""
    session.add_all(
        ActionEvidence(
            domain=domain,
            action=e.action,
            definition=e.definition,
            job_id=job_id,
            version=e.version,
            ok=e.ok,
            goal=e.goal[:2000],
            step=e.step[:2000],
            reason=e.reason[:2000],
        )
        for e in executions
    )


def evidence_of(session: Session, domain: str, pddl: PDDLDomain) -> dict[str, dict[str, Any]]:
    """Per meta-action of `pddl` (a version of `domain`): how many executions of its very
    definition reached its effects and how many failed, and the newest of them with their jobs
    (up to `EVIDENCE_LISTED`)."""
    out: dict[str, dict[str, Any]] = {}
    for meta in pddl.meta_actions:
        definition = action_definition(pddl, meta.name)
        where = (
            ActionEvidence.domain == domain,
            ActionEvidence.action == meta.name,
            ActionEvidence.definition == definition,
        )
        counts = dict(
            session.execute(
                select(ActionEvidence.ok, func.count()).where(*where).group_by(ActionEvidence.ok)
            ).all()
        )
        rows = session.scalars(
            select(ActionEvidence)
            .where(*where)
            .order_by(ActionEvidence.id.desc())
            .limit(EVIDENCE_LISTED)
        ).all()
        out[meta.name] = {
            "ok": int(counts.get(True, 0)),
            "failed": int(counts.get(False, 0)),
            "executions": [
                {
                    "ok": r.ok,
                    "job_id": r.job_id,
                    "version": r.version,
                    "goal": r.goal,
                    "step": r.step,
                    "reason": r.reason,
                    "at": r.created_at.isoformat() if r.created_at else None,
                }
                for r in rows
            ],
        }
    return out
