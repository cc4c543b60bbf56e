"""Scenario tables: each scene bundle's `scenarios.yaml` (goals with demonstrations and oracle
sequences), validated; the default one is the rearrangement scene's, the paper's Table I plus
`e`. Scenario ids are unique across all tables, so `--scenario ID` names one scene's row."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from domains_store.model import Literal as PddlLiteral
from domains_store.model import Position
from domains_store.names import check_name
from domains_store.pddl_parse import parse_literals
from scenarios.catalog import SCENES_DIR, SceneBundleError, list_scenes, validation_text
from scenarios.yaml_load import read_yaml_file

#: the default table: the paper's scene's
TABLE_FILE = SCENES_DIR / "rearrangement" / "scenarios.yaml"
Continuous = float | tuple[float, ...]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Demo(_Spec):
    """A demonstration for OD: key skills and partial parameters (names without '?')."""

    skills: tuple[str, ...]
    params: tuple[dict[str, str], ...]

    @model_validator(mode="after")
    def _check(self) -> Demo:
        if len(self.skills) != len(self.params):
            raise ValueError("a demo needs one parameter dict per skill")
        return self


class OracleStep(_Spec):
    """One basic skill call: `(action arg ...)` and values of its continuous parameters."""

    step: tuple[str, ...]
    continuous: dict[str, Continuous] = Field(default_factory=dict)

    @field_validator("step")
    @classmethod
    def _names(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("empty step")
        for w in v:
            check_name(w, "step word")
        return v


class Scenario(_Spec):
    """One row of a table."""

    id: str = Field(pattern=r"^[a-z][a-z0-9]*$")
    #: the scene of its table (a row does not say it)
    scene: str = Field(default="", pattern=r"^([a-z][a-z0-9_\-]*)?$")
    title: str
    goal: str
    initial: str
    variant: str | None = None
    min_length: int = Field(ge=1)
    key_actions: int = Field(ge=1)
    prior: str | None = None
    l_max: int = Field(ge=1)
    demo: Demo
    positions: dict[str, tuple[float, float, float]] = Field(default_factory=dict)
    oracle: tuple[OracleStep, ...]

    @field_validator("oracle", mode="before")
    @classmethod
    def _steps(cls, v: Any) -> Any:
        return [{"step": s} if isinstance(s, list | tuple) else s for s in v]

    @field_validator("goal")
    @classmethod
    def _goal(cls, v: str) -> str:
        parse_literals(v)
        return v

    def goal_literals(self) -> tuple[PddlLiteral, ...]:
        """The goal as literals."""
        return tuple(parse_literals(self.goal))

    def position_objects(self) -> tuple[Position, ...]:
        """The oracle's named positions."""
        return tuple(Position(n, xyz) for n, xyz in sorted(self.positions.items()))

    def plan(self) -> list[tuple[str, ...]]:
        """The oracle as plan steps."""
        return [s.step for s in self.oracle]


class ScenarioTable(_Spec):
    scene: str
    scenarios: tuple[Scenario, ...]

    @model_validator(mode="before")
    @classmethod
    def _rows_know_their_scene(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("scenarios"), list | tuple):
            rows = [
                {**row, "scene": data.get("scene", "")} if isinstance(row, dict) else row
                for row in data["scenarios"]
            ]
            return {**data, "scenarios": rows}
        return data

    @model_validator(mode="after")
    def _check(self) -> ScenarioTable:
        ids = [s.id for s in self.scenarios]
        if len(set(ids)) != len(ids):
            raise ValueError("duplicate scenario ids")
        for s in self.scenarios:
            if s.prior is not None and s.prior not in ids:
                raise ValueError(f"scenario {s.id}: unknown prior {s.prior}")
        return self


class UnknownScenario(KeyError):
    """No scenario of that id."""


def read_table(path: Path, scene: str | None = None) -> ScenarioTable:
    """The validated table in `path`, of scene `scene` (its `scene:` may be left out, and
    must be it if given); SceneBundleError naming the file and field otherwise."""
    data = read_yaml_file(path, SceneBundleError)
    if not isinstance(data, dict):
        raise SceneBundleError(f"{path}: a mapping with `scenarios:` is needed")
    if scene is not None:
        if data.get("scene", scene) != scene:
            raise SceneBundleError(
                f"{path}: scene {data.get('scene')!r} is not its bundle's {scene!r}"
            )
        data = {**data, "scene": scene}
    try:
        return ScenarioTable.model_validate(data)
    except ValidationError as exc:
        raise SceneBundleError(f"{path}: {validation_text(exc, data)}") from None


@functools.lru_cache(maxsize=1)
def load_table(path: Path = TABLE_FILE) -> ScenarioTable:
    """The default scenario table (the paper's scene's)."""
    return read_table(path, "rearrangement")


def all_tables() -> tuple[ScenarioTable, ...]:
    """Every scene's table (the scenes with a scenarios.yaml), by scene name."""
    return _tables(tuple((s.name, s.table_file) for s in list_scenes() if s.table_file))


@functools.lru_cache(maxsize=8)
def _tables(files: tuple[tuple[str, Path], ...]) -> tuple[ScenarioTable, ...]:
    tables = [load_table() if path == TABLE_FILE else read_table(path, n) for n, path in files]
    seen: dict[str, str] = {}
    for table in tables:
        for sc in table.scenarios:
            if sc.id in seen:
                raise SceneBundleError(
                    f"scenario id {sc.id!r} is in the tables of {seen[sc.id]} and {table.scene}; "
                    "ids must be unique across scenes"
                )
            seen[sc.id] = table.scene
    return tuple(tables)


def list_scenarios(scene: str | None = None) -> tuple[Scenario, ...]:
    """Every scenario of every table (of `scene` only, when given)."""
    return tuple(
        sc for t in all_tables() if scene is None or t.scene == scene for sc in t.scenarios
    )


def get_scenario(scenario_id: str) -> Scenario:
    """The scenario `scenario_id` of any table; UnknownScenario if there is none."""
    for s in list_scenarios():
        if s.id == scenario_id:
            return s
    known = ", ".join(s.id for s in list_scenarios())
    raise UnknownScenario(f"unknown scenario {scenario_id!r}; known: {known}")
