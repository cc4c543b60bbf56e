"""What the submit forms offer, from the scenes' data (as `GET /scenarios` has it): per scene
its predicates and skills with typed parameters, the objects that fit each type, variants and
domains; the scenario table; the methods."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.routes.scenarios import scene_out
from app.schemas import GoalIn, SceneOut
from app.state import Services
from domains_store.db.models import Domain
from domains_store.methods import METHOD_NAMES
from scenarios.catalog import list_scenes
from scenarios.knowledge import initial_kb
from scenarios.table import list_scenarios


def _fits(scene: SceneOut) -> dict[str, list[str]]:
    """For every parameter type of the scene's predicates and skills, the objects (and
    constants) of that type or below, from the scene's initial knowledge."""
    kb = initial_kb(scene.name)
    if kb is None:
        return {}
    types = {p.type for d in scene.predicate_details for p in d.parameters}
    types |= {p.type for s in scene.skill_details for p in s.parameters}
    return {t: list(kb.objects_of_type(t)) for t in sorted(types)}


def submit_catalog(services: Services, session: Session) -> dict[str, Any]:
    """JSON-able data for the submit page's forms."""
    domains: dict[str, list[str]] = {}
    for name, scene in session.execute(select(Domain.name, Domain.scene).order_by(Domain.name)):
        domains.setdefault(scene, []).append(name)
    scenes = {}
    for info in list_scenes():
        out = scene_out(services, info)
        scenes[out.name] = {
            "kind": out.kind,
            "description": out.description,
            "objects": out.objects,
            "predicates": [p.model_dump() for p in out.predicate_details],
            "skills": [s.model_dump() for s in out.skill_details],
            "variants": [v.model_dump() for v in out.variants],
            "fits": _fits(out),
            "default_domain": out.default_domain,
            "domains": domains.get(out.name, []),
        }
    scenarios = [
        {
            "id": sc.id,
            "title": sc.title,
            "scene": sc.scene,
            "goal": sc.goal,
            "variant": sc.variant,
            "sequence": list(sc.demo.skills),
            "parameters": [dict(p) for p in sc.demo.params],
        }
        for sc in list_scenarios()
    ]
    return {
        "scenes": scenes,
        "scenarios": scenarios,
        "methods": list(METHOD_NAMES),
        "default_method": GoalIn.model_fields["method"].default,
    }
