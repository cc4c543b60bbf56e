"""Job state transitions shared by the API, the workers and the reconciler.

Every transition is a conditional UPDATE (`WHERE status IN ...`), so two parties racing on one
job (a worker finishing while the reconciler declares it lost, a cancel while it starts) cannot
both win. Progress events go to a Redis list per job (`<prefix>:events:<job id>`), which the SSE
endpoint replays and follows; the Redis client is passed in, this module does not import it.
"""

from __future__ import annotations

import json
import logging
import time
from typing import Any, Protocol

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from domains_store.db.models import Job, JobStatus, utcnow
from domains_store.db.webhooks import emit
from domains_store.outcomes import JobOutcome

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
    """Move the job to a terminal `status` if it is in `from_statuses`; True if it moved. The
    outcome is `outcome`, or the result's `outcome` when there is one.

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
    moved = bool(getattr(res, "rowcount", 0))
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


def end_event(
    status: JobStatus, result: dict[str, Any] | None, error: str | None
) -> dict[str, Any]:
    return {"type": "end", "status": status.value, "result": result, "error": error}
