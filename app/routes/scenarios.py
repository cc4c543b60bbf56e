"""Scenes the robot can be put in, and their snapshots."""

from __future__ import annotations

import pathlib
from typing import Annotated

from fastapi import APIRouter, HTTPException, Path
from fastapi.responses import FileResponse

from app.deps import ServicesDep
from app.errors import READ, responses
from app.scenes import UnknownScene, get_scene, initial_kb, list_scenes
from app.schemas import CatalogOut, ScenarioOut, SceneOut
from app.state import RENDER_SNAPSHOT, Services
from scenarios.catalog import SceneInfo
from scenarios.table import load_table

router = APIRouter(tags=["scenarios"])


def _rendered(services: Services, scene: SceneInfo) -> pathlib.Path:
    return (services.settings.data_dir / "snapshots" / f"{scene.name}.png").resolve()


def _snapshot(services: Services, scene: SceneInfo) -> str | None:
    for cand in (scene.path("snapshot.png"), _rendered(services, scene)):
        if cand.is_file():
            return str(cand)
    return None


@router.get("/scenarios", response_model=CatalogOut, responses=responses(*READ))
def get_scenarios(services: ServicesDep) -> CatalogOut:
    """Every scene, with the predicates, skills and objects goals may name (known before the
    first job for physics-free scenes), and the scenario table (the paper's Table I)."""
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
    table = load_table()
    rows = [
        ScenarioOut(
            id=sc.id,
            title=sc.title,
            scene=table.scene,
            goal=sc.goal,
            initial=sc.initial,
            variant=sc.variant,
            demonstration={"sequence": list(sc.demo.skills), "parameters": list(sc.demo.params)},
        )
        for sc in table.scenarios
    ]
    return CatalogOut(scenes=out, scenarios=rows)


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
    if path is not None:
        return FileResponse(path, media_type="image/png")
    if scene.kind != "pybullet":
        raise HTTPException(404, f"scene {name!r} is physics-free and has no snapshot")
    # A worker renders it (the API never opens the simulator); one request queues it.
    key = f"{services.settings.redis_prefix}:snapshot:{scene.name}"
    if services.redis.set(key, "1", nx=True, ex=120):
        services.queue.enqueue_call(
            RENDER_SNAPSHOT, args=(scene.name, str(_rendered(services, scene))), timeout=120
        )
    raise HTTPException(404, f"no snapshot of {name!r} yet; a worker is rendering it, retry soon")
