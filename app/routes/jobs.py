"""Jobs: status, list, cancel, and the Server-Sent Events stream of a job's progress."""

from __future__ import annotations

import asyncio
import json
import random
import time
from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import APIRouter, Header, HTTPException, Path, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import StreamingResponse
from sqlalchemy.orm import Session

from app.auth import actor
from app.deps import Authorized, ServicesDep, SessionDep
from app.errors import DATABASE, TOKEN, errors
from app.events import markdown as event_table
from app.schemas import JobOut, JobOutcomeName, JobPage, JobStatusName
from app.state import Services
from app.streams import StreamRefused, Subscriber
from domains_store.db.lifecycle import cancel, end_event
from domains_store.db.models import TERMINAL, Job, JobStatus
from domains_store.db.store import find_jobs
from domains_store.names import NAME_PATTERN
from domains_store.outcomes import JobKind, JobOutcome

router = APIRouter(tags=["jobs"])

JobId = Annotated[str, Path(pattern=r"^[0-9a-f\-]{1,36}$", description="Job id.")]
_NO_JOB = "No job of that id."
_BAD_ID = "Not a job id (hexadecimal digits and dashes)."
KEEPALIVE_S = 15.0
#: the `kind` filter: one of the job kinds
_KIND = f"^({'|'.join(JobKind)})$"


def to_out(job: Job) -> JobOut:
    return JobOut(
        id=job.id,
        kind=job.kind,  # type: ignore[arg-type]
        domain=job.domain,
        scene=job.scene,
        status=job.status,  # type: ignore[arg-type]
        outcome=job.outcome,  # type: ignore[arg-type]
        request=job.request,
        progress=job.progress or {},
        result=job.result,
        error=job.error,
        base_version=job.base_version,
        result_version=job.result_version,
        attempts=job.attempts,
        cancel_requested=job.cancel_requested,
        created_at=job.created_at,
        started_at=job.started_at,
        finished_at=job.finished_at,
        submitted_by=job.submitted_by,
        cancelled_by=job.cancelled_by,
    )


def _get(session: Session, job_id: str) -> Job:
    job = session.get(Job, job_id)
    if job is None:
        raise HTTPException(404, f"unknown job {job_id!r}")
    return job


@router.get(
    "/jobs",
    response_model=JobPage,
    responses=errors({422: "A filter or `offset`/`limit` out of range.", **DATABASE}),
)
def list_jobs(
    session: SessionDep,
    status: JobStatusName | None = None,
    outcome: JobOutcomeName | None = None,
    domain: Annotated[str | None, Query(pattern=NAME_PATTERN)] = None,
    kind: Annotated[str | None, Query(pattern=_KIND)] = None,
    offset: Annotated[int, Query(ge=0, le=10**6)] = 0,
    limit: Annotated[int, Query(ge=1, le=200)] = 50,
) -> JobPage:
    """Jobs, newest first, filtered by status, outcome, domain and kind."""
    rows, total = find_jobs(
        session,
        status=status,
        outcome=outcome,
        domain=domain,
        kind=kind,
        offset=offset,
        limit=limit,
    )
    return JobPage(items=[to_out(j) for j in rows], total=total, offset=offset, limit=limit)


@router.get(
    "/jobs/{job_id}",
    response_model=JobOut,
    responses=errors({404: _NO_JOB, 422: _BAD_ID, **DATABASE}),
)
def get_job(job_id: JobId, session: SessionDep) -> JobOut:
    """Status, progress and (when finished) the outcome and result: solved by planning, learned
    (a verified extension stored as version N), not learned, with the checks and metrics."""
    return to_out(_get(session, job_id))


@router.post(
    "/jobs/{job_id}/cancel",
    status_code=202,
    response_model=JobOut,
    responses=errors(
        {
            **TOKEN,
            404: _NO_JOB,
            409: "The job has finished already.",
            422: _BAD_ID,
            503: "The database is unavailable.",
        }
    ),
    dependencies=[Authorized],
)
def cancel_job(
    job_id: JobId, request: Request, services: ServicesDep, session: SessionDep
) -> JobOut:
    """Cancel a job: a queued job is cancelled at once; a running one is asked to stop and is
    killed if it has not stopped within the grace period."""
    job = _get(session, job_id)
    if job.status in TERMINAL:
        raise HTTPException(409, f"job {job_id} already {job.status}")
    dropped = {"outcome": JobOutcome.CANCELLED, "message": "cancelled before it started"}
    moved = bool(cancel(session, [job_id], by=actor(request), result=dropped))
    session.commit()
    if moved:
        try:
            from rq.job import Job as RQJob
            from rq.serializers import JSONSerializer

            RQJob.fetch(job.rq_id or job_id, services.redis, JSONSerializer).cancel()
        except Exception:  # the RQ job may be gone already; the DB row is what counts
            pass
        services.publish(job_id, end_event(JobStatus.CANCELLED, dropped, None))
    else:
        services.publish(job_id, {"type": "status", "status": "cancel_requested"})
    session.refresh(job)
    return to_out(job)


def _format(seq: int, event: dict[str, object]) -> str:
    kind = str(event.get("type", "message")).replace("\n", " ")
    return f"id: {seq}\nevent: {kind}\ndata: {json.dumps(event, default=str)}\n\n"


async def _stream(sub: Subscriber, services: Services) -> AsyncIterator[str]:
    """The stream of `sub`'s events until its job's `end` (or the longest a job may run):
    what the hub hands it, keep-alive comments while nothing comes. It holds no database
    connection and no thread while it waits."""
    deadline = time.monotonic() + services.settings.max_budget_s + services.settings.job_margin_s
    # the first keep-alive comes after a random part of the interval: streams opened together
    # (a bench, a page reloaded by many) do not all write their keep-alives in the same tick
    wait = KEEPALIVE_S * random.uniform(0.2, 1.0)
    try:
        yield "retry: 2000\n\n"
        while time.monotonic() < deadline:
            try:
                seq, event = await asyncio.wait_for(sub.queue.get(), wait)
            except TimeoutError:
                wait = KEEPALIVE_S
                yield ": keepalive\n\n"
                continue
            yield _format(seq, event)
            if event.get("type") == "end":
                return
    finally:
        services.streams.unsubscribe(sub)


_EVENTS_DOC = (
    "Server-Sent Events, one per line group: `id:` the event's number in the job's stream, "
    "`event:` its type, `data:` JSON with `type` and the fields below. Comment lines (`:`) "
    "keep the connection alive. The stream ends after the `end` event.\n\n" + event_table()
)


@router.get(
    "/jobs/{job_id}/events",
    response_class=StreamingResponse,
    responses={
        200: {
            "content": {"text/event-stream": {"schema": {"type": "string"}}},
            "description": _EVENTS_DOC,
        },
        **errors(
            {
                404: _NO_JOB,
                422: _BAD_ID + " Or a Last-Event-ID that is not a number.",
                429: "This client has its maximum of open event streams "
                "(METASKILL_MAX_STREAMS_PER_CLIENT); Retry-After says when to try again.",
                503: "The service has its maximum of open event streams (METASKILL_MAX_STREAMS), "
                "or the database is unavailable.",
            }
        ),
    },
    # declared here: FastAPI's own declaration of an optional header says it may be null
    openapi_extra={
        "parameters": [
            {
                "name": "Last-Event-ID",
                "in": "header",
                "required": False,
                "description": "Resume after this event number (as an EventSource does).",
                "schema": {"type": "string", "pattern": "^[0-9]{1,18}$", "maxLength": 18},
            }
        ]
    },
)
async def job_events(
    job_id: JobId,
    request: Request,
    services: ServicesDep,
    last_event_id: Annotated[
        str | None,
        Header(
            alias="Last-Event-ID", max_length=18, pattern=r"^[0-9]{1,18}$", include_in_schema=False
        ),
    ] = None,
) -> StreamingResponse:
    """The job's events from the beginning (or after `Last-Event-ID`), then live until the
    job ends. Each event's data is JSON with a `type` (the table in the 200 response). At most
    METASKILL_MAX_STREAMS_PER_CLIENT streams from one client (429) and METASKILL_MAX_STREAMS in
    all (503) are open at once."""

    def exists() -> None:
        # a session of its own, closed before the stream starts: a stream holds none
        with services.sessions() as session:
            _get(session, job_id)

    await run_in_threadpool(exists)
    start = int(last_event_id) + 1 if last_event_id is not None else 0
    client = request.client.host if request.client is not None else "unknown"
    try:
        sub = services.streams.subscribe(job_id, start, client)
    except StreamRefused as exc:
        raise HTTPException(exc.status, exc.message, headers={"Retry-After": "5"}) from None
    return StreamingResponse(
        _stream(sub, services),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
