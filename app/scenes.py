"""What the API knows about scenes without opening a world: names, files, initial knowledge.

Physics-free (`kind: pddl`) scenes are data: the robot's initial knowledge base is their
initial domain over the problem's objects, read here exactly as the worker's world reads it.
Simulated scenes are built by workers; until a worker has stored their first version, the API
knows their names only (and a scene.yaml may list `objects` to check goals against).
"""

from __future__ import annotations

import functools
import logging

from domains_store.model import KnowledgeBase
from domains_store.pddl_parse import PDDLError, parse_domain, parse_problem
from scenarios.catalog import SceneInfo, UnknownScene, get_scene, list_scenes

log = logging.getLogger(__name__)

__all__ = [
    "SceneInfo",
    "UnknownScene",
    "get_scene",
    "initial_kb",
    "list_scenes",
    "variant_ok",
    "with_scene_objects",
]


def variant_ok(scene: SceneInfo, variant: str | None) -> bool:
    """True if `variant` (a checked name) names a problem file of a physics-free scene."""
    if variant is None:
        return True
    if scene.kind != "pddl":
        return True  # simulated scenes interpret variants themselves
    reserved = {scene.truth, scene.initial_domain}
    fname = f"{variant}.pddl"
    return fname not in reserved and scene.path(fname).is_file()


@functools.lru_cache(maxsize=128)
def initial_kb(scene_name: str, variant: str | None = None) -> KnowledgeBase | None:
    """The robot's initial knowledge of a physics-free scene (None for simulated scenes or a
    scene whose files do not parse)."""
    scene = get_scene(scene_name)
    if scene.kind != "pddl":
        return None
    try:
        truth = parse_domain(scene.read(scene.truth))
        problem = parse_problem(
            scene.read(scene.problem if variant is None else f"{variant}.pddl"), truth
        )
        initial = parse_domain(scene.read(scene.initial_domain))
    except (OSError, PDDLError, ValueError) as exc:
        log.error("scene %s does not load: %s", scene_name, exc)
        return None
    return KnowledgeBase(domain=initial, objects=problem.objects, scene=scene.name)


def with_scene_objects(kb: KnowledgeBase, scene_kb: KnowledgeBase) -> KnowledgeBase:
    """`kb` acting on the objects of `scene_kb` (see `KnowledgeBase.on_scene_objects`)."""
    return kb.on_scene_objects(scene_kb)
