"""What the API knows about scenes without opening a world: names, files, variants, and the
robot's initial knowledge of each (`scenarios.knowledge`: read from the scene's data, for the
simulated scene too, so goals are checked before any job exists)."""

from __future__ import annotations

import functools
import logging

from domains_store.model import KnowledgeBase
from scenarios.catalog import SceneInfo, UnknownScene, get_scene, list_scenes
from scenarios.knowledge import SceneDataError, scene_kb, variants

log = logging.getLogger(__name__)

__all__ = [
    "SceneInfo",
    "UnknownScene",
    "get_scene",
    "initial_kb",
    "list_scenes",
    "scene_variants",
    "variant_ok",
    "with_scene_objects",
]


@functools.lru_cache(maxsize=64)
def scene_variants(scene_name: str) -> tuple[str, ...]:
    """The scene's initial-state variants (scene files are package data: they do not change)."""
    return variants(get_scene(scene_name))


def variant_ok(scene: SceneInfo, variant: str | None) -> bool:
    """True if `variant` (a checked name) is None or one of the scene's variants."""
    return variant is None or variant in scene_variants(scene.name)


def initial_kb(scene_name: str, variant: str | None = None) -> KnowledgeBase | None:
    """The robot's initial knowledge of a scene in `variant` (None if the variant is unknown or
    the scene's files do not load; that is logged)."""
    try:
        return scene_kb(scene_name, variant)
    except KeyError:
        return None
    except SceneDataError as exc:
        log.error("%s", exc)
        return None


def with_scene_objects(kb: KnowledgeBase, scene_kb: KnowledgeBase) -> KnowledgeBase:
    """`kb` acting on the objects of `scene_kb` (see `KnowledgeBase.on_scene_objects`)."""
    return kb.on_scene_objects(scene_kb)
