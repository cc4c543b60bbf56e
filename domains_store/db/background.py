"""Jobs the service gives itself: a `certify` job after each new version (its soundness
figure). Their rows are jobs like any other (listed, followed, cancelled the same way), made
here, below the API and the workers, since a worker makes them after a commit."""

from __future__ import annotations

import logging
from typing import Any

from redis.exceptions import RedisError
from rq import Queue
from sqlalchemy.exc import DBAPIError
from sqlalchemy.orm import Session, sessionmaker

from domains_store.db.lifecycle import create, queued_job
from domains_store.db.models import Job
from domains_store.db.queue import enqueue_job
from domains_store.outcomes import JobKind
from domains_store.settings import Settings

log = logging.getLogger(__name__)


def certify_request(domain: str, scene: str, number: int, settings: Settings) -> dict[str, Any]:
    """What a certify job of version `number` is asked (its row's `request`)."""
    return {
        "domain": domain,
        "scene": scene,
        "version": number,
        "samples": settings.certify_samples,
        "seed": 0,
        "goal": "",
    }


def certify_job(
    domain: str, scene: str, number: int, settings: Settings, submitted_by: str | None = None
) -> Job | None:
    """The row of a queued `certify` job of version `number` (not added to a session; asked by
    `submitted_by`, None: the service), or None if certification is off
    (METASKILL_CERTIFY_SAMPLES=0). A commit adds it in its own transaction, so a version never
    lacks its certification job."""
    if settings.certify_samples <= 0:
        return None
    return queued_job(
        kind=JobKind.CERTIFY,
        domain=domain,
        scene=scene,
        request=certify_request(domain, scene, number, settings),
        base_version=number,
        timeout_s=settings.certify_budget_s + settings.job_margin_s,
        submitted_by=submitted_by,
    )


def practice_job(
    domain: str,
    scene: str,
    number: int,
    actions: list[str],
    settings: Settings,
    budget_s: float | None = None,
    submitted_by: str | None = None,
) -> Job | None:
    """The row of a queued `practice` job for the meta-actions `actions` version `number`
    added or changed (not added to a session; asked by `submitted_by`, None: the service),
    `budget_s` seconds for each (default METASKILL_PRACTICE_BUDGET_S); None if that is 0
    (practice off) or nothing is named."""
    budget = settings.practice_budget_s if budget_s is None else budget_s
    if budget <= 0 or not actions:
        return None
    request = {
        "domain": domain,
        "scene": scene,
        "version": number,
        "actions": list(actions),
        "budget_s": budget,
        "seed": 0,
        "goal": "",
    }
    return queued_job(
        kind=JobKind.PRACTICE,
        domain=domain,
        scene=scene,
        request=request,
        base_version=number,
        timeout_s=budget * len(actions) + settings.job_margin_s,
        submitted_by=submitted_by,
    )


def enqueue_stored(queue: Queue, job_id: str, timeout_s: float) -> None:
    """Put a stored job on the queue; a Redis fault leaves it queued in SQL, where the
    reconciler finds it."""
    try:
        enqueue_job(queue, job_id, job_id, timeout_s)
    except RedisError as exc:
        log.warning("job %s stays queued until the reconciler enqueues it: %s", job_id, exc)


def enqueue_certify(
    sessions: sessionmaker[Session],
    queue: Queue,
    settings: Settings,
    domain: str,
    scene: str,
    number: int,
    submitted_by: str | None = None,
) -> str | None:
    """Make and enqueue the `certify` job of version `number` of `domain` (`submitted_by` a
    user; None: the service after a commit); its id, or None if
    certification is off (METASKILL_CERTIFY_SAMPLES=0) or it could not be stored. A job left
    queued in SQL but not on the queue is enqueued by the reconciler, as any other."""
    job = certify_job(domain, scene, number, settings, submitted_by)
    if job is None:
        return None
    job_id, timeout = job.id, job.timeout_s
    try:
        with sessions() as s:
            create(s, job)
            s.commit()
    except DBAPIError as exc:
        log.warning("could not record the certify job of %s v%d: %s", domain, number, exc)
        return None
    enqueue_stored(queue, job_id, timeout)
    return job_id
