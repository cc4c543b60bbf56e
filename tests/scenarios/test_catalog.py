"""Reading a scene.yaml: its vocabulary block, the conventions for what it leaves out, and the
mistakes that are refused instead of silently ignored."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from scenarios.catalog import SceneInfo, get_scene
from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary

BASE = {"name": "shelf", "kind": "pddl", "description": "a test scene"}


def test_a_partial_vocabulary_block_takes_the_conventions_for_the_rest() -> None:
    info = SceneInfo.model_validate({**BASE, "vocabulary": {"discovery_predicates": ["on"]}})
    assert info.vocabulary.discovery_predicates == ("on",)
    assert info.vocabulary.position_type == DEFAULT_VOCABULARY.position_type
    assert info.vocabulary.navigation_parameters == ("?current_pos", "?goal_pos")


def test_a_scene_without_a_vocabulary_has_the_conventions() -> None:
    assert SceneInfo.model_validate(BASE).vocabulary == SceneVocabulary.conventions()


def test_a_vocabulary_key_at_the_top_level_is_an_error_naming_where_it_belongs() -> None:
    with pytest.raises(ValidationError, match="move discovery_predicates under `vocabulary:`"):
        SceneInfo.model_validate({**BASE, "discovery_predicates": ["on"]})


def test_a_misspelt_vocabulary_key_is_refused() -> None:
    with pytest.raises(ValidationError, match="reach_predicat"):
        SceneInfo.model_validate({**BASE, "vocabulary": {"reach_predicat": "near"}})


def test_a_vocabulary_cannot_be_made_without_every_field() -> None:
    with pytest.raises(TypeError):
        SceneVocabulary(position_type="position")  # type: ignore[call-arg]


def test_the_shipped_scenes_declare_their_vocabulary_where_it_is_read() -> None:
    assert get_scene("rearrangement").vocabulary.discovery_predicates == (
        "on",
        "inside",
        "open",
        "clear",
    )
    assert get_scene("pantry").vocabulary.discovery_predicates == ("inside", "covering", "closed")


def test_the_default_scene_is_the_scenario_tables() -> None:
    from domains_store.defaults import DEFAULT_SCENE
    from scenarios.table import load_table

    assert load_table().scene == DEFAULT_SCENE
    assert get_scene(DEFAULT_SCENE).name == DEFAULT_SCENE
