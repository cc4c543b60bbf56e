"""Worlds by scene kind: the one place that knows how to open a scene as a World."""

from __future__ import annotations

from collections.abc import Callable

from domains_store.model import KnowledgeBase
from scenarios.catalog import SceneInfo, get_scene
from workers.world import World

#: Opens a scene: (scene, variant, seed) -> (world, the robot's initial knowledge).
#: (scene, variant, seed, pictures) -> the world and the robot's initial knowledge
SceneOpener = Callable[[SceneInfo, str | None, int, bool], tuple[World, KnowledgeBase]]

_OPENERS: dict[str, SceneOpener] = {}


def register_world(kind: str, opener: SceneOpener) -> None:
    """Make scenes of `kind` openable (replacing any opener of that kind)."""
    _OPENERS[kind] = opener


def _open_pddl(
    scene: SceneInfo, variant: str | None, seed: int, pictures: bool
) -> tuple[World, KnowledgeBase]:
    from workers.symbolic.scene import open_pddl_scene

    return open_pddl_scene(scene, variant, seed)


def _open_pybullet(
    scene: SceneInfo, variant: str | None, seed: int, pictures: bool
) -> tuple[World, KnowledgeBase]:
    from workers.sim.scene import open_pybullet_scene  # type: ignore[import-not-found,unused-ignore]

    world, kb = open_pybullet_scene(scene, variant, seed, pictures)
    return world, kb


register_world("pddl", _open_pddl)
register_world("pybullet", _open_pybullet)


def open_scene(
    name: str, variant: str | None = None, seed: int = 0, *, pictures: bool = True
) -> tuple[World, KnowledgeBase]:
    """Open scene `name` (in initial-state `variant`, if the scene has variants) as a world,
    with the robot's initial knowledge of it (`pictures`: a simulated world that can render;
    without, it needs about 100 MB less). Raises UnknownScene for an unknown name."""
    scene = get_scene(name)
    return _OPENERS[scene.kind](scene, variant, seed, pictures)
