"""What the pages show, read from the database: domains, the version timeline (one page of
it), jobs. Small frozen records the templates render; no HTML here."""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from domains_store.db.evidence import soundness_of
from domains_store.db.models import TERMINAL, Demonstration, Domain, Job, VersionSoundness
from domains_store.db.store import count_versions, domains_with_counts, list_versions
from domains_store.outcomes import JobKind

#: versions per timeline page (a domain may have thousands)
PER_PAGE = 50
#: jobs in the recent lists
RECENT_JOBS = 20
#: learned positions listed on a domain page (a long history may hold thousands)
MAX_POSITIONS = 100


@dataclass(frozen=True)
class DomainRow:
    name: str
    scene: str
    head: int
    versions: int
    updated_at: datetime


@dataclass(frozen=True)
class JobRow:
    """A job in a list: what was asked, and how it stands."""

    id: str
    kind: str
    domain: str
    scene: str
    status: str
    outcome: str | None
    goal: str
    method: str
    created_at: datetime
    finished_at: datetime | None
    result_version: int | None
    submitted_by: str | None = None

    @property
    def finished(self) -> bool:
        return self.status in TERMINAL


@dataclass(frozen=True)
class VersionRow:
    """One version on the timeline; `marks` are head, initial, restored, rebased."""

    number: int
    parent: int | None
    message: str
    job_id: str | None
    created_at: datetime
    marks: tuple[str, ...]
    #: its newest certification, if any
    soundness: SoundnessView | None = None
    #: the user behind it
    made_by: str | None = None

    @property
    def is_head(self) -> bool:
        return "head" in self.marks


@dataclass(frozen=True)
class SoundnessView:
    """A version's newest certification, as the pages show it."""

    job_id: str | None
    sampled: int
    planned: int
    plans: int
    executed_ok: int
    sound: bool
    by_planner: tuple[tuple[str, int, int], ...]  # (planner, planned, executed ok)
    failures: tuple[dict[str, Any], ...]

    @property
    def label(self) -> str:
        """`sound: 14/14 plans` or `2 of 14 plans failed`."""
        if not self.plans:
            return "certified: no plan to try"
        if self.sound:
            return f"sound: {self.executed_ok}/{self.plans} plans"
        return f"{self.plans - self.executed_ok} of {self.plans} plans failed"


def soundness_view(row: VersionSoundness | None) -> SoundnessView | None:
    if row is None:
        return None
    r = row.report
    return SoundnessView(
        job_id=row.job_id,
        sampled=int(r.get("sampled", 0)),
        planned=int(r.get("planned", 0)),
        plans=int(r.get("plans", 0)),
        executed_ok=int(r.get("executed_ok", 0)),
        sound=bool(r.get("sound", False)),
        by_planner=tuple(
            (str(p), int(v.get("planned", 0)), int(v.get("executed_ok", 0)))
            for p, v in dict(r.get("by_planner", {})).items()
        ),
        failures=tuple(r.get("failures", ())),
    )


def soundness_for(session: Session, domain: Domain, number: int) -> SoundnessView | None:
    """Version `number`'s newest certification, or None."""
    return soundness_view(soundness_of(session, domain.id, [number]).get(number))


@dataclass(frozen=True)
class Timeline:
    """Page `page` (1 = newest) of a domain's versions."""

    rows: tuple[VersionRow, ...]
    page: int
    pages: int
    total: int


#: domains listed on the index page (by name)
MAX_DOMAINS = 200


def domain_rows(session: Session, limit: int = MAX_DOMAINS) -> list[DomainRow]:
    """The domains by name (at most `limit`), each with its version count."""
    return [
        DomainRow(d.name, d.scene, d.head_number, n, d.updated_at)
        for d, n in domains_with_counts(session, 0, limit)
    ]


def job_row(job: Job) -> JobRow:
    request = job.request or {}
    return JobRow(
        id=job.id,
        kind=job.kind,
        domain=job.domain,
        scene=job.scene,
        status=job.status,
        outcome=job.outcome,
        goal=str(request.get("goal", "")) or _background_goal(job.kind, request),
        method=str(request.get("method", "")),
        created_at=job.created_at,
        finished_at=job.finished_at,
        result_version=job.result_version,
        submitted_by=job.submitted_by,
    )


def _background_goal(kind: str, request: dict[str, Any]) -> str:
    """What a job the service gave itself is about, for the lists."""
    if kind == JobKind.CERTIFY:
        return f"certify v{request.get('version')}"
    if kind == JobKind.PRACTICE:
        return f"practise {', '.join(map(str, request.get('actions', [])))}"
    return ""


def recent_jobs(
    session: Session, domain: str | None = None, limit: int = RECENT_JOBS
) -> list[JobRow]:
    """The newest jobs (of `domain`, if given)."""
    q = select(Job)
    if domain is not None:
        q = q.where(Job.domain == domain)
    return [job_row(j) for j in session.scalars(q.order_by(Job.created_at.desc()).limit(limit))]


def _marks(number: int, parent: int | None, message: str, head: int) -> tuple[str, ...]:
    out = []
    if number == head:
        out.append("head")
    if parent is None:
        out.append("initial")
    if message.startswith("restored version"):
        out.append("restored")
    if message.endswith("(rebased)"):
        out.append("rebased")
    return tuple(out)


def timeline(session: Session, domain: Domain, page: int) -> Timeline:
    """Page `page` of the versions, newest first (a page number out of range is clamped)."""
    total = count_versions(session, domain)
    pages = max(1, math.ceil(total / PER_PAGE))
    page = min(max(1, page), pages)
    rows = list_versions(
        session, domain, offset=(page - 1) * PER_PAGE, limit=PER_PAGE, newest_first=True
    )
    certified = soundness_of(session, domain.id, [r[0] for r in rows])
    return Timeline(
        tuple(
            VersionRow(
                n,
                p,
                m,
                j,
                c,
                _marks(n, p, m, domain.head_number),
                soundness_view(certified.get(n)),
                b,
            )
            for n, p, _h, j, m, c, b in rows
        ),
        page,
        pages,
        total,
    )


def demonstration(session: Session, job_id: str) -> list[tuple[str, dict[str, Any]]]:
    """A demonstration job's key skills with their (partial) parameters."""
    demo = session.scalar(select(Demonstration).where(Demonstration.job_id == job_id))
    if demo is None:
        return []
    params = list(demo.parameters) or [{} for _ in demo.skills]
    return [(str(s), dict(p)) for s, p in zip(demo.skills, params, strict=False)]
