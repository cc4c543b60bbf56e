"""POST /goals and POST /demonstrations: check the request, create its job, answer 202.

The path of such a request reads in this module, `app.schemas` (the bodies),
`app.submissions` (the job rows) and `domains_store.db.queue` (the enqueue):

1. `post_goal` / `post_demonstration` (the token check is the route's dependency; FastAPI
   runs them in its thread pool) call `_submit`, which turns the body into `Submission`s
   (`submissions_of` → `_submission`: what can be checked without the database: budget,
   scenario defaults, scene, variant; a 422 if not; a portfolio's members);
2. `app.submissions.create_jobs` reads the domain's head, checks the goal (and
   demonstration) against it, inserts and commits the job rows and enqueues the RQ jobs
   with RQ's `enqueue_many` (`domains_store.db.queue.enqueue_jobs`);
3. `_submit` answers 202 with the job's URLs (`accepted`): the job is in the database and on
   the queue.

With METASKILL_FAST_SUBMIT, `app.fast_submit` serves these requests before FastAPI's routing
and in group commits, with the same answers; what it passes on reaches these routes."""

from __future__ import annotations

import dataclasses
import json
import logging
import uuid
from typing import Any

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import Response

from app.auth import actor
from app.deps import Authorized
from app.errors import BODY, TOKEN, errors
from app.schemas import DemonstrationIn, GoalIn, JobAccepted
from app.state import Services
from app.submissions import Submission, cancel_jobs, create_jobs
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


def _task_route(path: str, summary: str) -> Any:
    """The decorator of a POST route that answers 202 with a job (or a portfolio)."""
    return router.post(
        path,
        status_code=202,
        response_model=JobAccepted,
        responses=TASK_ERRORS,
        dependencies=[Authorized],
        summary=summary,
    )


@_task_route("/goals", "Submit a goal; the robot plans, and explores if planning is not enough.")
def post_goal(body: GoalIn, request: Request) -> Response:
    return _submit(request.app.state.services, body, actor(request))


@_task_route("/demonstrations", "Submit a goal with a demonstration of key skills.")
def post_demonstration(body: DemonstrationIn, request: Request) -> Response:
    return _submit(request.app.state.services, body, actor(request))


def _submit(
    services: Services, body: GoalIn | DemonstrationIn, submitted_by: str | None
) -> Response:
    """The 202 of the job created for `body` (asked for by user `submitted_by`), or of its
    portfolio: sent once the jobs are in the database and on the queue. Raises the
    HTTPException that says why there is no job (a portfolio is all or none: the members made
    are cancelled)."""
    subs = submissions_of(services, body, submitted_by)
    results = create_jobs(services, subs)
    failed = [r for r in results if isinstance(r, BaseException)]
    if failed:
        cancel_jobs(services, [r for r in results if isinstance(r, str)])
        raise failed[0]
    return accepted(subs)


def submissions_of(
    services: Services, body: GoalIn | DemonstrationIn, submitted_by: str | None
) -> list[Submission]:
    """The job `body` asks for (`_submission`), or the jobs of its portfolio of
    `body.portfolio` members (seeds `seed`, `seed`+1, ..., each knowing the others; the first
    is the group's)."""
    sub = dataclasses.replace(_submission(services, body), submitted_by=submitted_by)
    if body.portfolio == 1:
        return [sub]
    subs = [sub] + [
        dataclasses.replace(
            sub, body=body.model_copy(update={"seed": body.seed + i}), job_id=str(uuid.uuid4())
        )
        for i in range(1, body.portfolio)
    ]
    members = [s.job_id for s in subs]
    for i, s in enumerate(subs):
        s.portfolio = {"group": members[0], "member": i, "members": members}
    return subs


def accepted(subs: list[Submission]) -> Response:
    """The 202 of the jobs `subs` (one, or a portfolio's members), all made."""
    job_id = subs[0].job_id
    out: dict[str, Any] = {
        "job_id": job_id,
        "status": "queued",
        "status_url": f"/jobs/{job_id}",
        "events_url": f"/jobs/{job_id}/events",
    }
    if len(subs) > 1:
        out["portfolio"] = [s.job_id for s in subs]
    return Response(json.dumps(out).encode(), status_code=202, media_type="application/json")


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
    if not variant_ok(scene, variant):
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
