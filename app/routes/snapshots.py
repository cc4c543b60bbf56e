"""Pictures of a job's scene before and after it ran, rendered by the worker that ran it."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse

from app.deps import ServicesDep, SessionDep
from app.errors import DATABASE, errors
from app.routes.jobs import JobId
from domains_store.db.models import Job
from domains_store.snapshots import Which, job_picture, job_picture_missing
from scenarios.catalog import UnknownScene, get_scene

router = APIRouter(tags=["jobs"])


def physics_free(scene: str) -> bool:
    """True unless `scene` is a known simulated scene (only those have a camera)."""
    try:
        return not get_scene(scene).simulated
    except UnknownScene:
        return True


@router.get(
    "/jobs/{job_id}/snapshots/{which}.png",
    response_class=FileResponse,
    responses={
        200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
        **errors(
            {
                404: "No job of that id, or no such picture: a physics-free scene, a job that "
                "has not got that far, or one whose goal was not reached (no scene after it); "
                "the message says which.",
                422: "Not a job id, or not `before` or `after`.",
                **DATABASE,
            }
        ),
    },
)
def get_job_snapshot(
    job_id: JobId, which: Which, services: ServicesDep, session: SessionDep
) -> FileResponse:
    """The scene before the job ran (`before`) or after its plan (`after`), as the worker
    rendered it (simulated scenes only)."""
    job = session.get(Job, job_id)
    if job is None:
        raise HTTPException(404, f"unknown job {job_id!r}")
    data_dir = services.settings.data_dir
    png = job_picture(data_dir, job_id, which)
    if png.is_file():
        return FileResponse(png, media_type="image/png")
    why = job_picture_missing(data_dir, job_id, which, physics_free(job.scene), job.status)
    raise HTTPException(404, f"no picture {which} job {job_id}: {why}")
