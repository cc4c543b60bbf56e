"""GET /health: whether the database and Redis answer, and how many workers are alive."""

from __future__ import annotations

import time

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from sqlalchemy import text

from app.deps import ServicesDep
from app.schemas import HealthOut
from app.state import Services
from domains_store.db.lifecycle import WORKER_ALIVE_S, workers_alive_key

router = APIRouter(tags=["health"])


def workers_alive(services: Services) -> int:
    """Workers whose last heartbeat is at most WORKER_ALIVE_S old (their entries in the
    alive set; RQ's own worker registry is not rebuilt after Redis loses its data)."""
    key = workers_alive_key(services.settings.redis_prefix)
    pipe = services.redis.pipeline(transaction=False)
    pipe.zremrangebyscore(key, "-inf", time.time())
    pipe.zcard(key)
    return int(pipe.execute()[1])


@router.get(
    "/health",
    response_model=HealthOut,
    responses={
        503: {
            "model": HealthOut,
            "description": "The service cannot accept jobs: the database or Redis is down.",
        }
    },
)
def health(services: ServicesDep) -> JSONResponse:
    """`ok` when the database and Redis answer and a worker is alive; else `degraded`, with
    the reasons. 200 while jobs can be accepted (with no worker alive they wait in the queue),
    503 when they cannot."""
    db = redis = "ok"
    workers = 0
    reasons: list[str] = []
    try:
        with services.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception as exc:  # any failure of the database is reported, not raised
        db = f"error: {type(exc).__name__}"
        reasons.append("the database does not answer: no job can be accepted")
    try:
        services.redis.ping()
        workers = workers_alive(services)
    except Exception as exc:
        redis = f"error: {type(exc).__name__}"
        reasons.append("Redis does not answer: no job can be queued")
    if redis == "ok" and workers == 0:
        reasons.append(
            f"no worker alive (none sent a heartbeat in {WORKER_ALIVE_S:g} s): jobs wait in "
            "the queue"
        )
    accepting = db == "ok" and redis == "ok"
    body = HealthOut(
        status="ok" if not reasons else "degraded",
        database=db,
        redis=redis,
        queue=services.settings.queue_name,
        workers=workers,
        reasons=reasons,
    )
    return JSONResponse(body.model_dump(), status_code=200 if accepting else 503)
