"""The throughput pieces of POST /goals and /demonstrations, on with METASKILL_FAST_SUBMIT.

`HOT_PATHS` (served by `app.hotroute.HotPaths` before FastAPI's routing) hands each request's
`Submission`s to a group commit (`FastSubmit.jobs`, an `app.batcher.Batcher`): concurrent
requests share one `create_batch` on a batch thread, which runs `app.submissions.create_on`
and enqueues from RQ's job hash (`domains_store.db.queue.JobTemplate`); the Redis client packs
its commands with hiredis (`app.state.HiredisPacker`). The answers are those of the plain routes in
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

from app import submissions
from app.auth import actor
from app.batcher import Batcher
from app.deps import require_write
from app.hotroute import HotPath
from app.routes.goals import accepted, submissions_of
from app.schemas import DemonstrationIn, GoalIn
from app.state import Services
from app.submissions import Submission, batch_failed
from domains_store.db.queue import JobTemplate

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FastSubmit:
    """The group commit of job creation: its batcher and the RQ job hash the batches enqueue
    from."""

    jobs: Batcher[Submission, str]
    template: JobTemplate

    @staticmethod
    def start(services: Services) -> FastSubmit:
        """The pieces over `services`. PostgreSQL takes concurrent writers: with two batches in
        flight, one's commit (a WAL flush) overlaps the other's work. SQLite has one writer; a
        second batch would only wait."""
        template = JobTemplate(services.queue)
        jobs: Batcher[Submission, str] = Batcher(
            "jobs",
            lambda subs: create_batch(services, template, subs),
            batch_failed,
            concurrency=1 if services.sqlite else 2,
        )
        return FastSubmit(jobs, template)

    async def aclose(self) -> None:
        """Answer what is pending, then refuse new requests."""
        await self.jobs.aclose()

    def close(self) -> None:
        """Stop the batch threads."""
        self.jobs.shutdown()


def create_batch(
    services: Services, template: JobTemplate, subs: list[Submission]
) -> list[str | BaseException]:
    """Record and enqueue the jobs of `subs` (one batch, on a batch thread) on a connection
    of the pool, the RQ job hashes from `template`; per item its job id or its error. An
    exception (the database or Redis failing as a whole) is every item's (`batch_failed`)."""
    with services.engine.connect() as conn:
        domains = submissions.read_domains(conn, {s.domain for s in subs})
        return submissions.create_on(services, conn, subs, domains, template)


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
