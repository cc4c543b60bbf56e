"""Job creation: what POST /goals and POST /demonstrations do between the route and the 202.

`create_jobs` takes the checked requests of one call (`Submission`s, made by
`app.routes.goals`: a job, or a portfolio's members): it reads the heads of their domains in
one query (making a scene's default domain on first use), checks each goal (and
demonstration) against its domain's head knowledge, admits what the queue has room for,
inserts the accepted jobs in one transaction and puts them on the queue in one Redis pipeline
(`domains_store.db.queue.enqueue_jobs`). Only then are the requests answered, so every 202 is
a job that is in the database and on the queue. Each request gets its own outcome: a 4xx
naming what is wrong with it, or a 503 naming what was unavailable. `create_on` is the same on
a connection of the caller's (`app.fast_submit`'s batches of many requests).
"""

from __future__ import annotations

import logging
import uuid
from dataclasses import dataclass, field
from typing import Any, cast

from fastapi import HTTPException
from redis.exceptions import RedisError
from sqlalchemy import Connection, Table, bindparam, func, insert, select
from sqlalchemy.exc import DBAPIError, IntegrityError

from app.schemas import DemonstrationIn, GoalIn
from app.state import Services
from domains_store.db import lifecycle
from domains_store.db.lifecycle import finish
from domains_store.db.models import Demonstration, Domain, Job, JobStatus, utcnow
from domains_store.db.queue import JobSpec, JobTemplate, enqueue_jobs
from domains_store.db.store import DomainsFull, SceneMismatch, commit_version, ensure_domain
from domains_store.model import KnowledgeBase
from domains_store.outcomes import JobKind, JobOutcome
from domains_store.validation import Invalid, check_demonstration, parse_goal
from scenarios.catalog import SceneInfo
from scenarios.knowledge import initial_kb

log = logging.getLogger(__name__)

#: an accepted request of a batch: its index in the batch, its job row, its demonstration row
Accepted = tuple[int, dict[str, Any], dict[str, Any] | None]
#: per request of a batch: its job id, its error, or None while it is undecided
Results = list[str | BaseException | None]


@dataclass
class Submission:
    """A request body checked as far as it can be without the database, its scenario's
    defaults filled in (`app.routes.goals._submission`); `job_id` is the id its job gets."""

    body: GoalIn | DemonstrationIn
    scene: SceneInfo
    variant: str | None
    domain: str
    goal: str
    sequence: tuple[str, ...] = ()
    parameters: tuple[dict[str, str], ...] = ()
    #: the user who asked (None: nobody signed in)
    submitted_by: str | None = None
    job_id: str = field(default_factory=lambda: str(uuid.uuid4()))
    #: a member of a portfolio: {"group", "member", "members"} (the jobs' ids, first the group's)
    portfolio: dict[str, Any] | None = None

    @property
    def is_demonstration(self) -> bool:
        return isinstance(self.body, DemonstrationIn)


def create_jobs(services: Services, subs: list[Submission]) -> list[str | BaseException]:
    """Record and enqueue the jobs of `subs` (one request's: its job, or its portfolio's) on a
    connection of the pool, in the calling thread; per item its job id (the job is in the
    database and on the queue) or its HTTPException. If the database or Redis fails as a
    whole, raises the HTTPException (503) that every item would get, and nothing is stored."""
    try:
        with services.engine.connect() as conn:
            return create_on(services, conn, subs, read_domains(conn, {s.domain for s in subs}))
    except HTTPException:
        raise
    except Exception as exc:
        log.exception("creating %d jobs failed", len(subs))
        raise batch_failed(exc) from exc


def create_on(
    services: Services,
    conn: Connection,
    subs: list[Submission],
    domains: dict[str, DomainRow],
    template: JobTemplate | None = None,
) -> list[str | BaseException]:
    """`create_jobs` on `conn` once the domains `subs` name are read (`read_domains`): makes
    the missing default domains, checks each request against its domain's head, admits what
    the queue has room for, inserts the rows in one transaction and enqueues them in one Redis
    round trip (the RQ job hashes from `template`, else by RQ's `enqueue_many`)."""
    results: Results = [None] * len(subs)
    accepted: list[Accepted] = []
    _add_missing_domains(services, conn, subs, domains, results)
    for i, sub in enumerate(subs):
        if results[i] is not None:
            continue
        try:
            job, demo = _rows(services, conn, domains[sub.domain], sub)
        except HTTPException as exc:
            results[i] = exc
            continue
        accepted.append((i, job, demo))
    if accepted:
        accepted = _admit(services, conn, accepted, results)
    if services.sqlite:
        conn.commit()  # end the read transaction: SQLite cannot upgrade it safely
    if accepted:
        stored = _store(services, conn, accepted, results)
        _enqueue(services, conn, [accepted[k] for k in stored], results, template)
    return [r if r is not None else RuntimeError("no result") for r in results]


def cancel_jobs(services: Services, job_ids: list[str]) -> None:
    """Cancel the queued jobs `job_ids` (a portfolio that could not be made whole)."""
    if not job_ids:
        return
    with services.sessions() as session:
        for job_id in job_ids:
            finish(
                session,
                job_id,
                JobStatus.CANCELLED,
                from_statuses=(JobStatus.QUEUED,),
                result={
                    "outcome": JobOutcome.CANCELLED,
                    "message": "its portfolio could not be made",
                },
            )
        session.commit()


def _add_missing_domains(
    services: Services,
    conn: Connection,
    subs: list[Submission],
    domains: dict[str, DomainRow],
    results: Results,
) -> None:
    """Make each scene's default domain that `subs` name and that does not exist yet, and add
    it to `domains`; a request naming another unknown domain gets a 404 in `results` (so does
    every request of a domain that could not be made, with that error)."""
    missing = {s.domain for s in subs} - domains.keys()
    for name in sorted(missing):
        scene = next(s.scene for s in subs if s.domain == name)
        try:
            if name != scene.name:  # only a scene's default domain is made on first use
                raise HTTPException(
                    404,
                    f"unknown domain {name!r}; create it with POST /domains "
                    f'{{"name": "{name}", "scene": "{scene.name}"}}, or leave `domain` out '
                    f"to use the scene's default domain {scene.name!r}",
                )
            first = next(s.submitted_by for s in subs if s.domain == name)
            create_domain(services, name, scene, created_by=first)
        except HTTPException as exc:
            for i, s in enumerate(subs):
                if s.domain == name:
                    results[i] = HTTPException(exc.status_code, exc.detail)
    if missing:
        domains.update(read_domains(conn, missing))


@dataclass(frozen=True)
class DomainRow:
    """What a batch reads of a domain: its id, name, scene and head version (0: none yet)."""

    id: int
    name: str
    scene: str
    head: int
    archived: bool = False


_DOMAINS = cast(Table, Domain.__table__)
_DEMONSTRATIONS = cast(Table, Demonstration.__table__)
_READ_DOMAINS = select(
    _DOMAINS.c.id,
    _DOMAINS.c.name,
    _DOMAINS.c.scene,
    _DOMAINS.c.head_number,
    _DOMAINS.c.archived_at,
).where(_DOMAINS.c.name.in_(bindparam("names", expanding=True)))


def read_domains(conn: Connection, names: set[str]) -> dict[str, DomainRow]:
    """The domains of `names` that exist, by name (one query)."""
    rows = conn.execute(_READ_DOMAINS, {"names": sorted(names)}).all()
    return {r[1]: DomainRow(r[0], r[1], r[2], r[3], r[4] is not None) for r in rows}


def _kb(services: Services, conn: Connection, row: DomainRow, variant: str | None) -> Any:
    """The head's knowledge (on the variant's objects), cached: versions are immutable. A
    domain without a version yet is checked against the scene's initial knowledge."""
    if row.head == 0:
        return initial_kb(row.scene, variant)
    key = (row.id, row.head, variant)
    kb: KnowledgeBase | None = services.kb_cache.get(key)
    if kb is None:
        kb = services.kb_at(conn, row.id, row.name, row.head)
        if variant is not None:
            other = initial_kb(row.scene, variant)
            if other is not None:
                kb = kb.on_scene_objects(other)
        services.kb_cache.put(key, kb)
    return kb


def _goal(services: Services, row: DomainRow, sub: Submission, kb: Any) -> str:
    """The goal, checked against `kb`, normalised (cached per head and variant)."""
    key = (row.id, row.head, sub.variant, sub.goal)
    cached: str | Invalid | None = services.goal_cache.get(key)
    if cached is None:
        try:
            cached = " ".join(str(lit) for lit in parse_goal(sub.goal, kb))
        except Invalid as exc:
            cached = exc
        services.goal_cache.put(key, cached)
    if isinstance(cached, Invalid):
        raise HTTPException(422, str(cached))
    return cached


def _rows(
    services: Services, conn: Connection, row: DomainRow, sub: Submission
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The job row (and demonstration row) of an accepted submission; HTTPException if not."""
    if row.archived:
        raise HTTPException(409, f"domain {row.name!r} is archived: it takes no new jobs")
    if row.scene != sub.scene.name:
        raise HTTPException(
            409, f"domain {row.name!r} belongs to scene {row.scene!r}, not {sub.scene.name!r}"
        )
    kb = _kb(services, conn, row, sub.variant)
    goal = _goal(services, row, sub, kb)
    if sub.is_demonstration:
        try:
            check_demonstration(kb, sub.sequence, sub.parameters)
        except Invalid as exc:
            raise HTTPException(422, str(exc)) from None
    request = sub.body.model_dump(mode="json", exclude={"sequence", "parameters"})
    request["goal"] = goal
    request["domain"], request["scene"] = row.name, row.scene
    request["variant"] = sub.variant
    request["portfolio"] = sub.portfolio
    job = {
        "id": sub.job_id,
        "kind": (JobKind.DEMONSTRATION if sub.is_demonstration else JobKind.GOAL).value,
        "domain": row.name,
        "scene": row.scene,
        "status": JobStatus.QUEUED.value,
        "request": request,
        "progress": {},
        "base_version": row.head or None,
        "timeout_s": sub.body.budget_s + services.settings.job_margin_s,
        "rq_id": sub.job_id,
        "created_at": utcnow(),
        "submitted_by": sub.submitted_by,
    }
    demo = None
    if sub.is_demonstration:
        demo = {
            "job_id": sub.job_id,
            "domain": row.name,
            "goal": goal,
            "skills": list(sub.sequence),
            "parameters": [dict(p) for p in sub.parameters],
            "created_at": job["created_at"],
        }
    return job, demo


_COUNT_QUEUED = select(func.count()).select_from(Job).where(Job.status == JobStatus.QUEUED.value)


def _admit(
    services: Services,
    conn: Connection,
    accepted: list[Accepted],
    results: Results,
) -> list[Accepted]:
    """The accepted jobs the queue has room for (METASKILL_MAX_QUEUED_JOBS); the others get
    a 429 with Retry-After. One count per batch."""
    limit = services.settings.max_queued_jobs
    queued = int(conn.scalar(_COUNT_QUEUED) or 0)
    room = max(0, limit - queued)
    for i, _, _ in accepted[room:]:
        results[i] = queue_full(queued, limit)
    return accepted[:room]


def _store(
    services: Services,
    conn: Connection,
    accepted: list[Accepted],
    results: Results,
) -> list[int]:
    """Insert the accepted jobs in one transaction; on a conflict, one by one so that only the
    conflicting ones fail. Returns the indexes (into `accepted`) of those stored."""
    try:
        with services.write_lock:
            _insert(conn, [(job, demo) for _, job, demo in accepted])
        return list(range(len(accepted)))
    except IntegrityError as exc:
        conn.rollback()
        log.warning("batch of %d jobs conflicted (%s); inserting one by one", len(accepted), exc)
    except DBAPIError as exc:
        conn.rollback()
        log.error("could not record %d jobs: %s", len(accepted), exc)
        for i, _, _ in accepted:
            results[i] = db_unavailable()
        return []
    stored = []
    for k, (i, job, demo) in enumerate(accepted):
        try:
            with services.write_lock:
                _insert(conn, [(job, demo)])
            stored.append(k)
        except IntegrityError as exc:
            conn.rollback()
            log.warning("job %s conflicts: %s", job["id"], exc.orig)
            results[i] = HTTPException(409, "conflict with a concurrent change")
        except DBAPIError as exc:
            conn.rollback()
            log.error("could not record job %s: %s", job["id"], exc)
            results[i] = db_unavailable()
    return stored


def _insert(conn: Connection, rows: list[tuple[dict[str, Any], dict[str, Any] | None]]) -> None:
    """One executemany per table (Core, not the ORM's bulk path), then the commit."""
    lifecycle.insert_queued(conn, [job for job, _ in rows])
    demos = [demo for _, demo in rows if demo is not None]
    if demos:
        conn.execute(insert(_DEMONSTRATIONS), demos)
    conn.commit()


def _enqueue(
    services: Services,
    conn: Connection,
    stored: list[Accepted],
    results: Results,
    template: JobTemplate | None,
) -> None:
    """Queue the stored jobs in one Redis round trip; if Redis fails, they fail (in SQL too)."""
    if not stored:
        return
    specs = [JobSpec(job["id"], job["rq_id"], job["timeout_s"]) for _, job, _ in stored]
    try:
        enqueue_jobs(
            services.queue,
            specs,
            (services.settings.redis_prefix, {"type": "status", "status": "queued"}),
            template,
        )
    except RedisError as exc:
        log.error("could not enqueue %d jobs: %s", len(specs), exc)
        ids = [s.job_id for s in specs]
        try:
            with services.write_lock:
                lifecycle.fail_unqueued(conn, ids, f"could not enqueue: {exc}")
                conn.commit()
        except DBAPIError as db_exc:  # the reconciler re-enqueues jobs left queued
            conn.rollback()
            log.error("could not mark %d unqueued jobs failed: %s", len(ids), db_exc)
        for i, _, _ in stored:
            results[i] = queue_unavailable()
        return
    for i, job, _ in stored:
        results[i] = job["id"]


def create_domain(
    services: Services, name: str, scene: SceneInfo, created_by: str | None = None
) -> None:
    """A domain for `scene` (kept if it exists for that scene; 409 if for another), with the
    scene's initial knowledge as version 1 unless it has a version already."""
    reserved_for = reserved_scene(name)
    if reserved_for is not None and reserved_for != scene.name:
        raise HTTPException(
            409,
            f"domain name {name!r} is reserved for the default domain of scene {reserved_for!r}",
        )
    limit = services.settings.max_domains
    with services.write_lock, services.sessions() as session:
        try:
            domain = ensure_domain(
                session, name, scene.name, max_domains=limit, created_by=created_by
            )
        except SceneMismatch as exc:
            raise HTTPException(409, str(exc)) from None
        except DomainsFull:
            raise domains_full(limit) from None
        head = domain.head_number
    first = initial_kb(scene.name)
    if first is not None and head == 0:
        commit_version(
            services.sessions,
            name,
            first,
            base_number=None,
            message=f"initial knowledge of scene {scene.name}",
        )


def reserved_scene(name: str) -> str | None:
    """The scene whose default domain `name` is (a scene's name is its default domain's), or
    None: no other scene may have a domain of that name."""
    from scenarios.catalog import UnknownScene, get_scene

    try:
        return get_scene(name).name
    except UnknownScene:
        return None


def db_unavailable() -> HTTPException:
    return HTTPException(503, "the database is unavailable; the job was not recorded")


#: Retry-After (s) of a 429 when the queue is full
QUEUE_FULL_RETRY_S = 10


def queue_full(queued: int, limit: int) -> HTTPException:
    return HTTPException(
        429,
        f"the queue is full: {queued} jobs are waiting (METASKILL_MAX_QUEUED_JOBS={limit}); "
        f"retry in {QUEUE_FULL_RETRY_S} s",
        headers={"Retry-After": str(QUEUE_FULL_RETRY_S)},
    )


def domains_full(limit: int) -> HTTPException:
    return HTTPException(
        403,
        f"the service holds its maximum of {limit} domains (METASKILL_MAX_DOMAINS); "
        "use an existing domain",
    )


def queue_unavailable() -> HTTPException:
    return HTTPException(503, "the job queue (Redis) is unavailable; the job was not queued")


def batch_failed(exc: BaseException) -> BaseException:
    """The error each request of a batch gets when the batch failed as a whole."""
    if isinstance(exc, DBAPIError) and not isinstance(exc, IntegrityError):
        return db_unavailable()
    if isinstance(exc, RedisError):
        return queue_unavailable()
    return HTTPException(500, f"the job could not be created ({type(exc).__name__})")
