"""The throughput pieces of POST /goals and /demonstrations, on with METASKILL_FAST_SUBMIT.

`HOT_PATHS` (served by `app.hotroute.HotPaths` before FastAPI's routing) hands each request's
`Submission`s to a group commit (`FastSubmit.jobs`, an `app.batcher.Batcher`): concurrent
requests share one `create_batch` on a batch thread, which runs `app.submissions.create_on`
on that thread's own connection (`app.state.ThreadConnections`) and enqueues from RQ's job
hash (`domains_store.db.queue.JobTemplate`). The answers are those of the plain routes in
`app.routes.goals` (which serve every request these pass on); BENCHMARKS.md says what this
buys.
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass

from fastapi import Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response
from sqlalchemy import Connection
from sqlalchemy.exc import DBAPIError

from app import submissions
from app.auth import actor
from app.batcher import Batcher
from app.deps import require_write
from app.hotroute import HotPath
from app.routes.goals import accepted, submissions_of
from app.schemas import DemonstrationIn, GoalIn
from app.state import Services, ThreadConnections
from app.submissions import Submission, batch_failed
from domains_store.db.queue import JobTemplate

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FastSubmit:
    """The group commit of job creation: its batcher, the batch threads' connections and the
    RQ job hash the batches enqueue from."""

    jobs: Batcher[Submission, str]
    connections: ThreadConnections
    template: JobTemplate

    @staticmethod
    def start(services: Services) -> FastSubmit:
        """The pieces over `services`. PostgreSQL takes concurrent writers: with two batches in
        flight, one's commit (a WAL flush) overlaps the other's work. SQLite has one writer; a
        second batch would only wait."""
        connections = ThreadConnections(services.engine)
        template = JobTemplate(services.queue)
        jobs: Batcher[Submission, str] = Batcher(
            "jobs",
            lambda subs: create_batch(services, connections, template, subs),
            batch_failed,
            concurrency=1 if services.sqlite else 2,
        )
        return FastSubmit(jobs, connections, template)

    async def aclose(self) -> None:
        """Answer what is pending, then refuse new requests."""
        await self.jobs.aclose()

    def close(self) -> None:
        """Stop the batch threads, then close their connections."""
        self.jobs.shutdown()
        self.connections.close()


def create_batch(
    services: Services,
    connections: ThreadConnections,
    template: JobTemplate,
    subs: list[Submission],
) -> list[str | BaseException]:
    """Record and enqueue the jobs of `subs` (one batch); per item its job id or its error.

    Runs on a batch thread's own connection (`connections`). If that connection turns out to be
    lost (the database restarted or dropped it) at the batch's first query, it is replaced and
    the query retried once, as a pool's ping at checkout would have."""
    names = {s.domain for s in subs}
    conn = connections.get()
    try:
        domains = submissions.read_domains(conn, names)
    except DBAPIError as exc:
        if not exc.connection_invalidated:
            raise
        log.warning("the batch connection was lost (%s); reconnecting", exc.orig)
        connections.discard()
        conn = connections.get()
        domains = submissions.read_domains(conn, names)
    try:
        return submissions.create_on(services, conn, subs, domains, template)
    except DBAPIError as exc:
        if exc.connection_invalidated:
            connections.discard()
        raise
    finally:
        _end_transaction(connections, conn)


def _end_transaction(connections: ThreadConnections, conn: Connection) -> None:
    """Roll back what a batch left open (it stored nothing, or failed); a connection that
    cannot even do that is replaced."""
    if conn.closed or not conn.in_transaction():
        return
    try:
        conn.rollback()
    except DBAPIError as exc:
        log.warning("could not end a batch's transaction (%s); reconnecting", exc.orig)
        connections.discard()


async def post_task(body: GoalIn | DemonstrationIn, request: Request) -> Response:
    """POST /goals or /demonstrations through the group commit: the 202 of `body`'s job (or
    portfolio) once it is in the database and on the queue; raises the HTTPException that says
    why not (a portfolio is all or none: the members made are cancelled)."""
    services: Services = request.app.state.services
    if services.fast is None:
        raise RuntimeError("METASKILL_FAST_SUBMIT is off: no group commit")
    subs = submissions_of(services, body, actor(request))
    results = await asyncio.gather(
        *(services.fast.jobs.submit(s) for s in subs), return_exceptions=True
    )
    failed = [r for r in results if isinstance(r, BaseException)]
    if failed:
        made = [r for r in results if isinstance(r, str)]
        await run_in_threadpool(submissions.cancel_jobs, services, made)
        raise failed[0]
    return accepted(subs)


#: what `app.hotroute.HotPaths` serves before the routing (the routes' dependencies are the
#: check: a test keeps the two in step with `app.routes.goals`)
HOT_PATHS = {
    "/goals": HotPath(GoalIn, require_write, post_task),
    "/demonstrations": HotPath(DemonstrationIn, require_write, post_task),
}
