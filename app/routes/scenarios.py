"""Scenes the robot can be put in, and their snapshots."""

from __future__ import annotations

import pathlib
from typing import Annotated

from fastapi import APIRouter, HTTPException, Path
from fastapi.responses import FileResponse, JSONResponse, Response

from app.deps import ReadAuthorized, ServicesDep
from app.errors import READ_TOKEN, errors
from app.schemas import (
    CatalogOut,
    ParamOut,
    PredicateOut,
    ScenarioOut,
    SceneOut,
    SkillOut,
    TypeOut,
    VariantOut,
)
from app.state import Services
from domains_store.db.queue import RENDER_SNAPSHOT
from domains_store.model import Param
from domains_store.names import NAME_PATTERN
from domains_store.snapshots import scene_picture
from scenarios.catalog import SceneInfo, UnknownScene, get_scene, list_scenes
from scenarios.knowledge import initial_kb, scene_variants
from scenarios.rearrangement import load_rearrangement
from scenarios.table import list_scenarios

router = APIRouter(tags=["scenarios"])


def _rendered(services: Services, scene: SceneInfo) -> pathlib.Path:
    return scene_picture(services.settings.data_dir, scene.name)


def _snapshot(services: Services, scene: SceneInfo) -> str | None:
    for cand in (scene.path("snapshot.png"), _rendered(services, scene)):
        if cand.is_file():
            return str(cand)
    return None


def request_render(services: Services, scene: SceneInfo) -> None:
    """Ask a worker to render the scene's picture and its labels (the API never opens the
    simulator); one request per two minutes at most queues it."""
    key = f"{services.settings.redis_prefix}:snapshot:{scene.name}"
    if services.redis.set(key, "1", nx=True, ex=120):
        services.queue.enqueue_call(
            RENDER_SNAPSHOT, args=(scene.name, str(_rendered(services, scene))), timeout=120
        )


def _params(params: tuple[Param, ...]) -> list[ParamOut]:
    return [ParamOut(name=p.name.lstrip("?"), type=p.type) for p in params]


def _variants(scene: SceneInfo) -> list[VariantOut]:
    described: dict[str, str] = {}
    if scene.simulated:
        described = {n: v.description for n, v in load_rearrangement(scene).variants.items()}
    return [
        VariantOut(name=v, description=described.get(v, "")) for v in scene_variants(scene.name)
    ]


def scene_out(services: Services, scene: SceneInfo) -> SceneOut:
    """What a scene lets goals and demonstrations name, from its data (empty lists if its
    files do not load, which is logged)."""
    kb = initial_kb(scene.name)
    snapshot = f"/scenes/{scene.name}/snapshot.png" if _snapshot(services, scene) else None
    out = SceneOut(
        name=scene.name,
        kind=scene.kind,
        description=scene.description.strip(),
        predicates=[],
        skills=[],
        objects={},
        snapshot_url=snapshot,
        default_domain=scene.name,
        variants=_variants(scene),
    )
    if kb is None:
        return out
    dom = kb.domain
    return out.model_copy(
        update={
            "predicates": [p.name for p in dom.predicates],
            "skills": [a.name for a in dom.actions],
            "objects": {o: list(t) for o, t in kb.objects},
            "predicate_details": [
                PredicateOut(name=p.name, parameters=_params(p.params)) for p in dom.predicates
            ],
            "skill_details": [
                SkillOut(name=a.name, parameters=_params(a.parameters)) for a in dom.actions
            ],
            "constants": dict(dom.constants),
            "types": [TypeOut(name=t.name, parent=t.parent) for t in dom.types],
            "positions": [p.name for p in kb.positions],
        }
    )


@router.get("/scenarios", response_model=CatalogOut)  # package data only: no error to expect
def get_scenarios(services: ServicesDep) -> CatalogOut:
    """Every scene, with what goals and demonstrations may name in it (objects with their
    types, predicates and skills with typed parameters, constants, variants: read from the
    scene's data, before any job), and the scenario table (the paper's Table I)."""
    out = [scene_out(services, scene) for scene in list_scenes()]
    rows = [
        ScenarioOut(
            id=sc.id,
            title=sc.title,
            scene=sc.scene,
            goal=sc.goal,
            initial=sc.initial,
            variant=sc.variant,
            demonstration={"sequence": list(sc.demo.skills), "parameters": list(sc.demo.params)},
        )
        for sc in list_scenarios()
    ]
    return CatalogOut(scenes=out, scenarios=rows)


RENDERING_S = 2  # Retry-After while a worker renders a picture


@router.get(
    "/scenes/{name}/snapshot.png",
    response_class=FileResponse,
    responses={
        200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}}},
        **errors(
            {
                202: "None rendered yet: a worker is asked to render it; retry after the "
                "`Retry-After` seconds (the body says so too).",
                404: "No scene of that name, or a physics-free scene (no picture).",
                422: "Not a scene name.",
                503: "Redis is unavailable (the render could not be asked for).",
                **READ_TOKEN,
            }
        ),
    },
    dependencies=[ReadAuthorized],  # with reads closed, only an authorised caller renders
)
def get_snapshot(
    name: Annotated[str, Path(pattern=NAME_PATTERN)], services: ServicesDep
) -> Response:
    """A picture of the scene (simulated scenes; rendered by a worker or shipped with it). The
    first request asks a worker to render it and gets 202 with `Retry-After`."""
    try:
        scene = get_scene(name)
    except UnknownScene as exc:
        raise HTTPException(404, str(exc.args[0])) from None
    path = _snapshot(services, scene)
    if path is not None:
        return FileResponse(path, media_type="image/png")
    if not scene.simulated:
        raise HTTPException(404, f"scene {name!r} is physics-free and has no snapshot")
    request_render(services, scene)
    return JSONResponse(
        {"detail": f"rendering: a worker is drawing {name!r}; retry in {RENDERING_S} s"},
        status_code=202,
        headers={"Retry-After": str(RENDERING_S)},
    )
