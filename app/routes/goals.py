"""POST /goals and POST /demonstrations: check the request, create its job, answer 202.

The whole flow of such a request is in this module and `app.submissions`:

1. `post_goal` / `post_demonstration` (the token check is the route's dependency) call
   `_submit`, which turns the body into a `Submission` (`_submission`: what can be checked
   without the database: budget, scenario defaults, scene, variant; a 422 if not);
2. `app.submissions.submit` hands it to the next group commit, `create_jobs`: the domain's
   head is read, the goal (and demonstration) checked against it, the job row inserted and
   committed, the RQ job enqueued (`domains_store.db.queue.enqueue_jobs`);
3. `_submit` answers 202 with the job's URLs: the job is in the database and on the queue.

`app.hotroute.HotPaths` calls these same endpoints for a valid JSON body before FastAPI's
routing (`HOT_PATHS`); what it passes on reaches the routes below as usual."""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import json
import logging
import uuid
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from app.auth import actor
from app.deps import Authorized, require_write
from app.errors import BODY, TOKEN, errors
from app.hotroute import HotPath
from app.schemas import DemonstrationIn, GoalIn, JobAccepted
from app.state import Services
from app.submissions import Submission, submit
from scenarios.catalog import UnknownScene, get_scene
from scenarios.knowledge import variant_ok
from scenarios.table import UnknownScenario, get_scenario

log = logging.getLogger(__name__)
router = APIRouter(tags=["goals"])

#: what POST /goals and POST /demonstrations answer besides 202
TASK_ERRORS = errors(
    {
        **BODY,
        **TOKEN,
        404: "The body names a `domain` that does not exist (create it with POST /domains; "
        "without `domain` the scene's default domain is used, made on first use).",
        409: "The domain belongs to another scene, or the job conflicts with a concurrent change.",
        422: "Invalid input, naming the culprit: a schema violation (a list of field errors); "
        "an unknown scene, scenario or variant; a goal that is empty, malformed, or names an "
        "unknown predicate or object, or one of the wrong type or arity; a demonstration "
        "naming an unknown skill or parameter, or an object of the wrong type; a budget above "
        "METASKILL_MAX_BUDGET_S.",
        403: "The body names no `domain` and the scene's default domain does not exist yet, "
        "but the service holds its maximum of domains (METASKILL_MAX_DOMAINS).",
        429: "The queue is full (METASKILL_MAX_QUEUED_JOBS jobs wait): retry after the "
        "`Retry-After` seconds.",
        503: "The database or Redis is unavailable: the job was not recorded (or, if Redis "
        "refused it, it is recorded as failed).",
    }
)


@router.post(
    "/goals",
    status_code=202,
    response_model=JobAccepted,
    responses=TASK_ERRORS,
    dependencies=[Authorized],
    summary="Submit a goal; the robot plans, and explores if planning is not enough.",
)
async def post_goal(body: GoalIn, request: Request) -> Response:
    return await _submit(request.app.state.services, body, actor(request))


@router.post(
    "/demonstrations",
    status_code=202,
    response_model=JobAccepted,
    responses=TASK_ERRORS,
    dependencies=[Authorized],
    summary="Submit a goal with a demonstration of key skills.",
)
async def post_demonstration(body: DemonstrationIn, request: Request) -> Response:
    return await _submit(request.app.state.services, body, actor(request))


async def _submit(
    services: Services, body: GoalIn | DemonstrationIn, submitted_by: str | None
) -> Response:
    """The 202 of a job created for `body` (asked for by user `submitted_by`): sent once the
    job is in the database and on the queue. Raises the HTTPException that says why there is
    no job."""
    sub = _submission(services, body)
    sub.submitted_by = submitted_by
    members: list[str] | None = None
    if body.portfolio == 1:
        job_id = await submit(services, sub)
    else:
        members, job_id = await _submit_portfolio(services, sub, body)
    out: dict[str, Any] = {
        "job_id": job_id,
        "status": "queued",
        "status_url": f"/jobs/{job_id}",
        "events_url": f"/jobs/{job_id}/events",
    }
    if members is not None:
        out["portfolio"] = members
    return Response(json.dumps(out).encode(), status_code=202, media_type="application/json")


async def _submit_portfolio(
    services: Services, sub: Submission, body: GoalIn | DemonstrationIn
) -> tuple[list[str], str]:
    """The jobs of a portfolio of `body.portfolio` members (seeds `seed`, `seed`+1, ...), each
    knowing the others; all or none: if one cannot be made, those made are cancelled."""
    subs = [sub] + [
        dataclasses.replace(
            sub, body=body.model_copy(update={"seed": body.seed + i}), job_id=str(uuid.uuid4())
        )
        for i in range(1, body.portfolio)
    ]
    members = [s.job_id for s in subs]
    for i, s in enumerate(subs):
        s.portfolio = {"group": members[0], "member": i, "members": members}
    made = await asyncio.gather(*(submit(services, s) for s in subs), return_exceptions=True)
    failed = [r for r in made if isinstance(r, BaseException)]
    if failed:
        done = [r for r in made if isinstance(r, str)]
        await run_in_threadpool(_drop, services, done)
        raise failed[0]
    return members, members[0]


def _drop(services: Services, job_ids: list[str]) -> None:
    """Cancel the queued jobs `job_ids` (a portfolio that could not be made whole)."""
    from domains_store.db.lifecycle import finish
    from domains_store.db.models import JobStatus
    from domains_store.outcomes import JobOutcome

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


def _submission(services: Services, body: GoalIn | DemonstrationIn) -> Submission:
    """What the request asks for, its scenario's defaults filled in, checked as far as it can
    be without the database (a 422 naming the culprit if not)."""
    if body.budget_s > services.settings.max_budget_s:
        raise HTTPException(422, f"budget_s: at most {services.settings.max_budget_s:g} s")
    scene_name, variant, goal = body.scene, body.variant, body.goal
    sequence: tuple[str, ...] = ()
    parameters: tuple[dict[str, str], ...] = ()
    if isinstance(body, DemonstrationIn):
        sequence = tuple(body.sequence or ())
        parameters = tuple(dict(p) for p in body.parameters)
    if body.scenario is not None:
        try:
            sc = get_scenario(body.scenario)
        except UnknownScenario as exc:
            raise HTTPException(422, f"scenario: {exc.args[0]}") from None
        table_scene = sc.scene
        if scene_name is not None and scene_name != table_scene:
            raise HTTPException(
                422, f"scene: scenario {sc.id!r} is in scene {table_scene!r}, not {scene_name!r}"
            )
        scene_name = table_scene
        variant = variant if variant is not None else sc.variant
        goal = goal if goal is not None else sc.goal
        if isinstance(body, DemonstrationIn) and body.sequence is None:
            sequence, parameters = sc.demo.skills, sc.demo.params
    assert scene_name is not None and goal is not None  # the schema's validator saw to it
    try:
        scene = get_scene(scene_name)
    except UnknownScene as exc:
        raise HTTPException(422, f"scene: {exc.args[0]}") from None
    if not _variant_ok(scene.name, variant):
        raise HTTPException(422, f"variant: scene {scene.name!r} has no variant {variant!r}")
    return Submission(
        body=body,
        scene=scene,
        variant=variant,
        domain=body.domain or scene_name,
        goal=goal,
        sequence=sequence,
        parameters=parameters,
    )


@functools.lru_cache(maxsize=1024)
def _variant_ok(scene: str, variant: str | None) -> bool:
    """Scene files are package data: whether a variant exists does not change."""
    return variant_ok(get_scene(scene), variant)


#: what `app.hotroute.HotPaths` serves before the routing (the routes' dependencies are the
#: check: a test keeps the two in step)
HOT_PATHS = {
    "/goals": HotPath(GoalIn, require_write, post_goal),
    "/demonstrations": HotPath(DemonstrationIn, require_write, post_demonstration),
}
