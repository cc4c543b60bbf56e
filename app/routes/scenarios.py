"""Scenes the robot can be put in, and their snapshots."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Path
from fastapi.responses import FileResponse

from app.deps import ServicesDep
from app.errors import READ, responses
from app.scenes import UnknownScene, get_scene, initial_kb, list_scenes
from app.schemas import SceneOut
from scenarios.catalog import SceneInfo

router = APIRouter(tags=["scenarios"])


def _snapshot(services: ServicesDep, scene: SceneInfo) -> str | None:
    for cand in (
        scene.path("snapshot.png"),
        services.settings.data_dir / "snapshots" / f"{scene.name}.png",
    ):
        if cand.is_file():
            return str(cand)
    return None


@router.get("/scenarios", response_model=list[SceneOut], responses=responses(*READ))
def get_scenarios(services: ServicesDep) -> list[SceneOut]:
    """Every scene, with the predicates, skills and objects goals may name."""
    out = []
    for scene in list_scenes():
        kb = initial_kb(scene.name)
        out.append(
            SceneOut(
                name=scene.name,
                kind=scene.kind,
                description=scene.description.strip(),
                predicates=[p.name for p in kb.domain.predicates] if kb else [],
                skills=[a.name for a in kb.domain.actions] if kb else [],
                objects={o: list(t) for o, t in kb.objects} if kb else {},
                snapshot_url=f"/scenes/{scene.name}/snapshot.png"
                if _snapshot(services, scene)
                else None,
            )
        )
    return out


@router.get(
    "/scenes/{name}/snapshot.png",
    response_class=FileResponse,
    responses={
        200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
        **responses(*READ),
    },
)
def get_snapshot(
    name: Annotated[str, Path(pattern=r"^[a-z][a-z0-9_\-]{0,99}$")], services: ServicesDep
) -> FileResponse:
    """A picture of the scene (simulated scenes; rendered by a worker or shipped with it)."""
    try:
        scene = get_scene(name)
    except UnknownScene as exc:
        raise HTTPException(404, str(exc.args[0])) from None
    path = _snapshot(services, scene)
    if path is None:
        raise HTTPException(404, f"scene {name!r} has no snapshot")
    return FileResponse(path, media_type="image/png")
