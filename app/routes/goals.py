"""POST /goals and POST /demonstrations: validate, record the job, enqueue it."""

from __future__ import annotations

import logging
import uuid
from dataclasses import dataclass

from fastapi import APIRouter, HTTPException
from redis.exceptions import RedisError
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.deps import Authorized, ServicesDep, SessionDep
from app.errors import WRITE, responses
from app.scenes import UnknownScene, get_scene, initial_kb, variant_ok, with_scene_objects
from app.schemas import DemonstrationIn, GoalIn, JobAccepted
from app.state import Services, enqueue_job
from app.validation import Invalid, check_demonstration, parse_goal
from domains_store.db.lifecycle import finish
from domains_store.db.models import Demonstration, Domain, Job, JobStatus
from domains_store.db.store import SceneMismatch, commit_version, ensure_domain
from domains_store.model import KnowledgeBase
from scenarios.table import UnknownScenario, get_scenario, load_table

log = logging.getLogger(__name__)
router = APIRouter(tags=["goals"])


@dataclass(frozen=True)
class Target:
    """What a request is about, with the scenario's defaults filled in."""

    scene: str
    variant: str | None
    domain: str
    goal: str
    sequence: tuple[str, ...]
    parameters: tuple[dict[str, str], ...]
    scenario: str | None


def resolve(body: GoalIn | DemonstrationIn) -> Target:
    """Scene, variant, goal and demonstration: from the body, else from its scenario."""
    scene, variant, goal = body.scene, body.variant, body.goal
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
        table_scene = load_table().scene
        if scene is not None and scene != table_scene:
            raise HTTPException(
                422, f"scene: scenario {sc.id!r} is in scene {table_scene!r}, not {scene!r}"
            )
        scene = table_scene
        variant = variant if variant is not None else sc.variant
        goal = goal if goal is not None else sc.goal
        if isinstance(body, DemonstrationIn) and body.sequence is None:
            sequence, parameters = sc.demo.skills, sc.demo.params
    assert scene is not None and goal is not None  # the schema's validator saw to it
    return Target(scene, variant, body.domain or scene, goal, sequence, parameters, body.scenario)


def _domain_and_kb(
    services: Services, session: Session, target: Target
) -> tuple[Domain, KnowledgeBase | None]:
    try:
        scene = get_scene(target.scene)
    except UnknownScene as exc:
        raise HTTPException(422, f"scene: {exc.args[0]}") from None
    if not variant_ok(scene, target.variant):
        raise HTTPException(422, f"variant: scene {scene.name!r} has no variant {target.variant!r}")
    domain = session.scalar(select(Domain).where(Domain.name == target.domain))
    if domain is None:
        try:
            domain = ensure_domain(session, target.domain, scene.name)
        except SceneMismatch as exc:
            raise HTTPException(409, str(exc)) from None
        first = initial_kb(scene.name)
        if first is not None and domain.head_number == 0:
            commit_version(
                services.sessions,
                domain.name,
                first,
                base_number=None,
                message=f"initial knowledge of scene {scene.name}",
            )
            session.refresh(domain)
    elif domain.scene != scene.name:
        raise HTTPException(
            409, f"domain {domain.name!r} belongs to scene {domain.scene!r}, not {scene.name!r}"
        )
    kb = services.head_kb(session, domain)
    if kb is not None and target.variant is not None:
        other = initial_kb(scene.name, target.variant)
        if other is not None:
            kb = with_scene_objects(kb, other)
    return domain, kb


def _submit(services: Services, session: Session, body: GoalIn | DemonstrationIn) -> JobAccepted:
    settings = services.settings
    if body.budget_s > settings.max_budget_s:
        raise HTTPException(422, f"budget_s: at most {settings.max_budget_s:g} s")
    target = resolve(body)
    domain, kb = _domain_and_kb(services, session, target)
    try:
        goal = parse_goal(target.goal, kb)
        if isinstance(body, DemonstrationIn):
            check_demonstration(kb, target.sequence, target.parameters)
    except Invalid as exc:
        raise HTTPException(422, str(exc)) from None
    kind = "demonstration" if isinstance(body, DemonstrationIn) else "goal"
    request = body.model_dump(mode="json", exclude={"sequence", "parameters"})
    request["goal"] = " ".join(str(lit) for lit in goal)
    request["domain"], request["scene"] = domain.name, domain.scene
    request["variant"] = target.variant
    job_id = str(uuid.uuid4())
    timeout = body.budget_s + settings.job_margin_s
    job = Job(
        id=job_id,
        kind=kind,
        domain=domain.name,
        scene=domain.scene,
        status=JobStatus.QUEUED.value,
        request=request,
        progress={},
        base_version=domain.head_number or None,
        timeout_s=timeout,
        rq_id=job_id,
    )
    if services.sqlite:
        session.commit()  # end the read transaction first: SQLite cannot upgrade it safely
    with services.write_lock:
        session.add(job)
        session.flush()  # the job row first: the demonstration refers to it
        if isinstance(body, DemonstrationIn):
            session.add(
                Demonstration(
                    job_id=job_id,
                    domain=domain.name,
                    goal=request["goal"],
                    skills=list(target.sequence),
                    parameters=[dict(p) for p in target.parameters],
                )
            )
        session.commit()
    try:
        enqueue_job(
            services.queue,
            job_id,
            job_id,
            timeout,
            (settings.redis_prefix, {"type": "status", "status": "queued"}),
        )
    except RedisError as exc:
        log.error("could not enqueue job %s: %s", job_id, exc)
        finish(
            session,
            job_id,
            JobStatus.FAILED,
            from_statuses=(JobStatus.QUEUED,),
            error=f"could not enqueue: {exc}",
        )
        session.commit()
        raise HTTPException(503, "the job queue (Redis) is unavailable") from None
    return JobAccepted(
        job_id=job_id,
        status="queued",
        status_url=f"/jobs/{job_id}",
        events_url=f"/jobs/{job_id}/events",
    )


@router.post(
    "/goals",
    status_code=202,
    response_model=JobAccepted,
    responses=responses(*WRITE),
    dependencies=[Authorized],
    summary="Submit a goal; the robot plans, and explores if planning is not enough.",
)
def post_goal(body: GoalIn, services: ServicesDep, session: SessionDep) -> JobAccepted:
    return _submit(services, session, body)


@router.post(
    "/demonstrations",
    status_code=202,
    response_model=JobAccepted,
    responses=responses(*WRITE),
    dependencies=[Authorized],
    summary="Submit a goal with a demonstration of key skills.",
)
def post_demonstration(
    body: DemonstrationIn, services: ServicesDep, session: SessionDep
) -> JobAccepted:
    return _submit(services, session, body)
