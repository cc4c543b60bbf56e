"""The catalog of scenes: every folder `scenarios/scenes/<name>/` with a `scene.yaml`.

A scene is a world the robot can be put in. `kind: pddl` scenes are physics-free: a ground-truth
domain and problem the world executes, and the (damaged) initial domain the robot starts with.
`kind: pybullet` scenes are simulated; their spec is read by `scenarios.rearrangement`.
This module reads data only: it imports neither PyBullet nor the workers.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from scenarios.vocabulary import DEFAULT_VOCABULARY, SceneVocabulary

#: the keys of a scene.yaml's `vocabulary:` block
_VOCABULARY_KEYS = tuple(f.name for f in dataclasses.fields(SceneVocabulary))

SCENES_DIR = Path(__file__).resolve().parent / "scenes"
#: the scene of knowledge made from PDDL files given by hand (`metaskill explore --world pddl`),
#: which names no scene of the catalog: it cannot be opened, and fits any scene's objects it has
FILES_SCENE = "pddl"


class SceneInfo(BaseModel):
    """What every scene declares in its `scene.yaml`."""

    model_config = ConfigDict(extra="allow", frozen=True)

    name: str = Field(pattern=r"^[a-z][a-z0-9_\-]*$")
    kind: Literal["pybullet", "pddl"]
    description: str = ""
    #: physics-free scenes: the ground truth, its problem, and the robot's initial domain
    truth: str | None = None
    problem: str | None = None
    initial_domain: str | None = None
    #: the names of its domain that exploration treats specially (positions, navigation,
    #: reach, deny-listed skills, volatile and discovery predicates); the keys a scene leaves
    #: out are `SceneVocabulary.conventions`'
    vocabulary: SceneVocabulary = DEFAULT_VOCABULARY
    folder: Path = Field(default=Path("."), exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _no_stale_vocabulary(cls, data: Any) -> Any:
        """A vocabulary key at the top level (where `discovery_predicates` once was) is an
        error naming its place, not an extra field nobody reads."""
        if isinstance(data, Mapping):
            stale = [k for k in _VOCABULARY_KEYS if k in data]
            if stale:
                raise ValueError(
                    f"scene {data.get('name')!r}: move {', '.join(stale)} under `vocabulary:`"
                    " in scene.yaml (a scene's vocabulary is read only from there)"
                )
        return data

    @field_validator("vocabulary", mode="before")
    @classmethod
    def _vocabulary_block(cls, value: Any) -> Any:
        """A `vocabulary:` block: the keys it gives, the conventions for the others (a
        misspelt key stays in and is refused)."""
        if isinstance(value, Mapping):
            return {**dataclasses.asdict(DEFAULT_VOCABULARY), **value}
        return value

    def path(self, relative: str) -> Path:
        """A file of this scene."""
        return self.folder / relative

    def read(self, relative: str | None) -> str:
        if relative is None:
            raise ValueError(f"scene {self.name} declares no such file")
        return self.path(relative).read_text()


class UnknownScene(KeyError):
    """No scene of that name."""


@functools.lru_cache(maxsize=1)
def _scenes() -> dict[str, SceneInfo]:
    out: dict[str, SceneInfo] = {}
    if not SCENES_DIR.exists():
        return out
    for spec in sorted(SCENES_DIR.glob("*/scene.yaml")):
        data = yaml.safe_load(spec.read_text()) or {}
        info = SceneInfo.model_validate({**data, "folder": spec.parent})
        if info.name != spec.parent.name:
            raise ValueError(f"{spec}: name {info.name!r} differs from its folder")
        out[info.name] = info
    return out


def list_scenes() -> tuple[SceneInfo, ...]:
    """All scenes, sorted by name."""
    return tuple(_scenes().values())


def get_scene(name: str) -> SceneInfo:
    """The scene called `name`; UnknownScene if there is none."""
    try:
        return _scenes()[name]
    except KeyError:
        known = ", ".join(sorted(_scenes())) or "none"
        raise UnknownScene(f"unknown scene {name!r}; known: {known}") from None
