"""A job's states and transitions, the one module that writes job rows: the API, the workers
and the reconciler call it.

    create -> queued --claim--> running --finish, fail--> succeeded | failed | cancelled
    queued --cancel, finish--> cancelled        running --requeue, declare_lost--> queued
    queued: renew_rq_id     running: heartbeat, record_progress, set_base_version
    queued or running: request_cancel (a running job stops at its next heartbeat)

Every transition is a conditional UPDATE (`WHERE status IN ...`), so two parties racing on one
job (a worker finishing while the reconciler declares it lost, a cancel while it starts) cannot
both win. None commits unless its docstring says so: the caller commits, possibly together with
a new domain version. Progress events go to a Redis list per job (`<prefix>:events:<job id>`),
which the SSE endpoint replays and follows; the Redis client is passed in, this module does not
import it.
"""

from __future__ import annotations

import enum
import json
import logging
import time
import uuid
from collections.abc import Sequence
from datetime import datetime
from typing import Any, Protocol, cast

from sqlalchemy import ColumnElement, Connection, Table, delete, func, insert, select, update
from sqlalchemy.orm import Session, aliased

from domains_store.db.models import TERMINAL, Domain, Job, JobStatus, utcnow
from domains_store.db.webhooks import emit
from domains_store.outcomes import JobKind, JobOutcome

#: the job table, for the Core statements on a connection (the request path's batches)
_JOBS = cast(Table, Job.__table__)

log = logging.getLogger(__name__)

EVENTS_TTL_S = 7 * 24 * 3600
MAX_EVENTS = 5000


class EventSink(Protocol):
    """The part of a Redis client used for events."""

    def rpush(self, name: str, *values: str) -> Any: ...

    def expire(self, name: str, time: int) -> Any: ...

    def ltrim(self, name: str, start: int, end: int) -> Any: ...


def events_key(prefix: str, job_id: str) -> str:
    return f"{prefix}:events:{job_id}"


#: a worker that has not sent a heartbeat for this long is not counted as alive
WORKER_ALIVE_S = 15.0


def workers_alive_key(prefix: str) -> str:
    """A sorted set: worker name -> time (epoch s) until which its last heartbeat counts. Each
    heartbeat re-adds the worker, so the set is whole again seconds after Redis lost it."""
    return f"{prefix}:workers:alive"


def publish_event(sink: EventSink | None, prefix: str, job_id: str, event: dict[str, Any]) -> None:
    """Append `event` (JSON-able, with a "type") to the job's event list; never raises."""
    if sink is None:
        return
    key = events_key(prefix, job_id)
    try:
        sink.rpush(key, json.dumps({**event, "time": time.time()}, default=str))
        sink.expire(key, EVENTS_TTL_S)
    except Exception as exc:  # progress is best effort: a lost event must not fail a job
        log.warning("could not publish event for job %s: %s", job_id, exc)


def queued_job(
    *,
    kind: JobKind,
    domain: str,
    scene: str,
    request: dict[str, Any],
    base_version: int | None,
    timeout_s: float,
    submitted_by: str | None = None,
) -> Job:
    """A new queued job under a fresh id, its RQ copy named by the same id, submitted by the
    user `submitted_by` (None: the service itself); not added to a session yet (`create` adds
    it)."""
    job_id = str(uuid.uuid4())
    return Job(
        id=job_id,
        kind=kind.value,
        domain=domain,
        scene=scene,
        status=JobStatus.QUEUED.value,
        request=request,
        progress={},
        base_version=base_version,
        timeout_s=timeout_s,
        rq_id=job_id,
        created_at=utcnow(),
        submitted_by=submitted_by,
    )


def create(session: Session, job: Job) -> None:
    """nothing -> queued: add the new row `job` (from `queued_job`) to the session; it is stored
    when the caller commits. ValueError if `job` is not queued."""
    if job.status != JobStatus.QUEUED.value:
        raise ValueError(f"a new job is queued, not {job.status}")
    session.add(job)


def insert_queued(connection: Connection, rows: Sequence[dict[str, Any]]) -> None:
    """nothing -> queued, for many at once: one INSERT of the new job rows `rows` (column
    values, status `queued`) on a Core `connection` (the request path's batched write; no
    ORM objects). Does not commit. ValueError if a row is not queued."""
    for row in rows:
        if row.get("status") != JobStatus.QUEUED.value:
            raise ValueError(f"a new job is queued, not {row.get('status')}")
    connection.execute(insert(_JOBS), list(rows))


def fail_unqueued(connection: Connection, job_ids: Sequence[str], error: str) -> None:
    """queued -> failed, on a Core `connection`: the jobs `job_ids` whose rows were stored but
    that could not be put on the queue (those no longer queued are left). Does not commit."""
    connection.execute(
        update(_JOBS)
        .where(_JOBS.c.id.in_(list(job_ids)), _JOBS.c.status == JobStatus.QUEUED.value)
        .values(status=JobStatus.FAILED.value, finished_at=utcnow(), error=error[:4000])
    )


def add_finished(
    session: Session,
    *,
    kind: JobKind,
    domain: str,
    scene: str,
    status: JobStatus,
    outcome: JobOutcome | None,
    request: dict[str, Any],
    result: dict[str, Any] | None,
    base_version: int | None,
    result_version: int | None,
    started_at: datetime,
    finished_at: datetime,
) -> str:
    """nothing -> `status` (terminal): add a job that ran already, created when it started, for a
    history seeded at once (a benchmark of the pages); its id. ValueError if `status` is not
    terminal."""
    if not status.terminal:
        raise ValueError(f"a finished job is succeeded, failed or cancelled, not {status}")
    job_id = str(uuid.uuid4())
    session.add(
        Job(
            id=job_id,
            kind=kind.value,
            domain=domain,
            scene=scene,
            status=status.value,
            outcome=outcome.value if outcome else None,
            request=request,
            progress={},
            result=result,
            base_version=base_version,
            result_version=result_version,
            created_at=started_at,
            started_at=started_at,
            finished_at=finished_at,
        )
    )
    return job_id


class Claim(enum.Enum):
    """What a `claim` found."""

    CLAIMED = "claimed"  # queued -> running: the caller runs it
    GONE = "gone"  # not queued any more (claimed, finished, cancel asked) or no such job
    BUSY = "busy"  # still queued: its domain has its maximum of jobs running


def claim(
    session: Session, job_id: str, *, worker: str, max_running: int, rq_id: str | None = None
) -> Claim:
    """queued -> running (one more attempt, started and beating now, run by `worker`; its RQ copy
    `rq_id` if given, whichever of the job's copies it is), unless a cancel was asked or the
    job's domain has `max_running` jobs running already. Commits the claim (or rolls back),
    which releases the domain's row."""
    domain = session.scalar(select(Job.domain).where(Job.id == job_id))
    if domain is None:
        return Claim.GONE
    # The domain's row is locked (PostgreSQL) so that claims of its jobs count one at a time.
    # The count is part of the UPDATE itself: on SQLite, where FOR UPDATE means nothing, two
    # claims could each read "none running" before either wrote, but one statement is atomic.
    session.execute(select(Domain.id).where(Domain.name == domain).with_for_update())
    other = aliased(Job)
    running = (
        select(func.count())
        .select_from(other)
        .where(other.domain == domain, other.status == JobStatus.RUNNING.value)
        .scalar_subquery()
    )
    now = utcnow()
    values: dict[str, Any] = {} if rq_id is None else {"rq_id": rq_id}
    res = session.execute(
        update(Job)
        .where(
            Job.id == job_id,
            Job.status == JobStatus.QUEUED.value,
            Job.cancel_requested.is_(False),
            running < max_running,
        )
        .values(
            status=JobStatus.RUNNING.value,
            started_at=now,
            heartbeat_at=now,
            attempts=Job.attempts + 1,
            worker=worker,
            **values,
        )
    )
    if _moved(res):
        session.commit()
        return Claim.CLAIMED
    session.rollback()
    row = session.execute(select(Job.status, Job.cancel_requested).where(Job.id == job_id)).first()
    if row is not None and row[0] == JobStatus.QUEUED.value and not row[1]:
        return Claim.BUSY  # still queued: only the domain's limit kept it
    return Claim.GONE


def heartbeat(session: Session, job_id: str, progress: dict[str, Any]) -> bool:
    """running -> running: stamp the heartbeat now and store the latest `progress`. True while
    the run should go on: the job is still running and nobody asked it to cancel."""
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == JobStatus.RUNNING.value)
        .values(heartbeat_at=utcnow(), progress=progress)
    )
    cancel = session.scalar(select(Job.cancel_requested).where(Job.id == job_id))
    return _moved(res) and not cancel


def record_progress(session: Session, job_id: str, progress: dict[str, Any]) -> None:
    """Any state, unchanged: store `progress` as the job's summary (after its end: how it
    ended)."""
    session.execute(update(Job).where(Job.id == job_id).values(progress=progress))


def set_base_version(session: Session, job_id: str, base: int | None) -> None:
    """Any state, unchanged: the job runs on version `base` of its domain."""
    session.execute(update(Job).where(Job.id == job_id).values(base_version=base))


def retries_left(job: Job, max_attempts: int) -> bool:
    """True if a running `job` whose run was lost goes back to the queue (`requeue`,
    `declare_lost`) rather than failing: it has attempts left and no cancel was asked."""
    return job.attempts < max_attempts and not job.cancel_requested


def attempt_rq_id(job_id: str, attempts: int) -> str:
    """The RQ id of the next attempt of a job that made `attempts` attempts."""
    return f"{job_id}-a{attempts + 1}"


def requeue(session: Session, job_id: str, rq_id: str, *, attempts: int) -> bool:
    """running -> queued (its RQ copy `rq_id`, no worker), if it is still in the run that made
    its `attempts` attempts (its run was cut short); True if it moved."""
    return _requeue(session, job_id, rq_id, Job.attempts == attempts)


def declare_lost(
    session: Session, job_id: str, rq_id: str, *, heartbeat_at: datetime | None
) -> bool:
    """running -> queued (its RQ copy `rq_id`, no worker), if its heartbeat is still
    `heartbeat_at`, as when it was found silent (its worker is gone); True if it moved."""
    return _requeue(session, job_id, rq_id, Job.heartbeat_at == heartbeat_at)


def _requeue(session: Session, job_id: str, rq_id: str, guard: ColumnElement[bool]) -> bool:
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == JobStatus.RUNNING.value)
        .where(guard)
        .values(status=JobStatus.QUEUED.value, rq_id=rq_id, worker=None)
    )
    return _moved(res)


def renew_rq_id(session: Session, job_id: str, old: str | None, new: str) -> bool:
    """queued -> queued: the job's RQ copy is `new` instead of `old` (which was lost), if it is
    still queued under `old`; True if it changed."""
    same = Job.rq_id.is_(None) if old is None else Job.rq_id == old
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == JobStatus.QUEUED.value)
        .where(same)
        .values(rq_id=new)
    )
    return _moved(res)


def request_cancel(session: Session, job_ids: Sequence[str], by: str | None) -> None:
    """queued or running, unchanged: the jobs `job_ids` are asked to cancel (now, by `by`): a
    queued one is not claimed any more, a running one stops at its next heartbeat. A finished
    job is left as it is."""
    session.execute(
        update(Job)
        .where(Job.id.in_(list(job_ids)), Job.status.notin_(TERMINAL))
        .values(cancel_requested=True, cancel_requested_at=utcnow(), cancelled_by=by)
    )


def cancel(
    session: Session, job_ids: Sequence[str], *, by: str | None, result: dict[str, Any]
) -> list[str]:
    """`request_cancel`, then queued -> cancelled (with `result`) for each job still queued;
    the ids of those cancelled at once (a running one stops later, a finished one stays)."""
    request_cancel(session, job_ids, by)
    queued = (JobStatus.QUEUED,)
    return [
        job_id
        for job_id in job_ids
        if finish(session, job_id, JobStatus.CANCELLED, from_statuses=queued, result=result)
    ]


def fail(
    session: Session,
    job_id: str,
    error: str,
    *,
    from_statuses: tuple[JobStatus, ...] = (JobStatus.RUNNING,),
) -> bool:
    """`from_statuses` (running) -> failed with `error`; True if it moved (`finish`)."""
    return finish(session, job_id, JobStatus.FAILED, from_statuses=from_statuses, error=error)


def _moved(res: object) -> bool:
    """True if the UPDATE's result `res` changed a row."""
    return bool(getattr(res, "rowcount", 0))


def finish(
    session: Session,
    job_id: str,
    status: JobStatus,
    *,
    from_statuses: tuple[JobStatus, ...] = (JobStatus.RUNNING,),
    result: dict[str, Any] | None = None,
    error: str | None = None,
    result_version: int | None = None,
    outcome: str | None = None,
) -> bool:
    """`from_statuses` (running) -> `status` (terminal); True if it moved. The outcome is
    `outcome`, or the result's `outcome` when there is one.

    Does not commit: the caller commits (possibly together with a new domain version)."""
    values: dict[str, Any] = {"status": status.value, "finished_at": utcnow()}
    if outcome is None and result is not None and isinstance(result.get("outcome"), str):
        outcome = result["outcome"]
    if outcome is None and status is JobStatus.CANCELLED:
        outcome = JobOutcome.CANCELLED.value
    if outcome is not None:
        values["outcome"] = str(outcome)  # a JobOutcome's value, as a plain string
    if result is not None:
        values["result"] = result
    if error is not None:
        values["error"] = error[:4000]
    if result_version is not None:
        values["result_version"] = result_version
    res = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status.in_([s.value for s in from_statuses]))
        .values(**values)
    )
    moved = _moved(res)
    if moved:
        row = session.execute(select(Job.kind, Job.domain).where(Job.id == job_id)).first()
        emit(
            session,
            "job.finished",
            {
                "job_id": job_id,
                "kind": row.kind if row is not None else None,
                "domain": row.domain if row is not None else None,
                "status": status.value,
                "outcome": values.get("outcome"),
                "result_version": result_version,
                "error": (error or "")[:500],
            },
        )
    return moved


def follow_renamed_domain(session: Session, old: str, new: str) -> None:
    """Every job of domain `old`, whatever its state, names domain `new` (a renamed domain's
    history follows it). Does not commit."""
    session.execute(update(Job).where(Job.domain == old).values(domain=new))


def delete_domain_jobs(session: Session, domain: str) -> None:
    """Remove every job row of `domain` (a benchmark's own domain, cleaned up after it; the
    service never deletes jobs). Does not commit."""
    session.execute(delete(Job).where(Job.domain == domain))


def end_event(
    status: JobStatus, result: dict[str, Any] | None, error: str | None
) -> dict[str, Any]:
    return {"type": "end", "status": status.value, "result": result, "error": error}
