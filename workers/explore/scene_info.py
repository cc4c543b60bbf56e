"""What exploration takes from a knowledge base's catalogued scene: its vocabulary, its
volatile predicates, and how to open it in another variant (for re-checking recorded goals)."""

from __future__ import annotations

from typing import Any

from domains_store.model import KnowledgeBase
from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary
from workers.explore.verification import VariantOpener
from workers.world import World


def _scene_info(kb: KnowledgeBase) -> Any:
    """The catalog entry of `kb`'s scene, or None if it has none or the catalog lacks it."""
    if not kb.scene:
        return None
    from scenarios.catalog import UnknownScene, get_scene

    try:
        return get_scene(kb.scene)
    except UnknownScene:
        return None


def scene_vocabulary(kb: KnowledgeBase) -> SceneVocabulary:
    """The vocabulary of `kb`'s scene (the default one if it has no catalogued scene)."""
    info = _scene_info(kb)
    return info.vocabulary if info is not None else DEFAULT_VOCABULARY


def volatile_predicates(kb: KnowledgeBase) -> tuple[str, ...]:
    """Predicates of `kb`'s scene the robot does not measure when it observes (`in-reach`: it
    knows it from its own navigation, as the domain says)."""
    return scene_vocabulary(kb).volatile_predicates


def scene_opener(kb: KnowledgeBase, seed: int = 0) -> VariantOpener | None:
    """Opens `kb`'s catalogued scene in a variant, or None if it has no catalogued scene."""
    if _scene_info(kb) is None:
        return None

    def open_variant(variant: str) -> tuple[World, KnowledgeBase]:
        from workers.worlds import open_scene

        return open_scene(kb.scene, variant or None, seed, pictures=False)

    return open_variant
