"""GET /health: the database and Redis answer, and how many workers listen."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from rq import Worker
from sqlalchemy import text

from app.deps import ServicesDep
from app.schemas import HealthOut

router = APIRouter(tags=["health"])


@router.get(
    "/health",
    response_model=HealthOut,
    responses={503: {"model": HealthOut, "description": "The database or Redis is down."}},
)
def health(services: ServicesDep) -> JSONResponse:
    db = redis = "ok"
    workers = 0
    try:
        with services.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception as exc:  # any failure of the database is reported, not raised
        db = f"error: {type(exc).__name__}"
    try:
        services.redis.ping()
        workers = Worker.count(queue=services.queue)
    except Exception as exc:
        redis = f"error: {type(exc).__name__}"
    ok = db == "ok" and redis == "ok"
    body = HealthOut(
        status="ok" if ok else "degraded",
        database=db,
        redis=redis,
        queue=services.settings.queue_name,
        workers=workers,
    )
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)
