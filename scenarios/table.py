"""The scenario table (`scenarios/scenarios.yaml`): the paper's Table I plus `e`, validated."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from domains_store.model import Literal as PddlLiteral
from domains_store.model import Position
from domains_store.names import check_name
from domains_store.pddl_parse import parse_literals

TABLE_FILE = Path(__file__).resolve().parent / "scenarios.yaml"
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
    """One row of the table."""

    id: str = Field(pattern=r"^[a-z][a-z0-9]*$")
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


@functools.lru_cache(maxsize=1)
def load_table(path: Path = TABLE_FILE) -> ScenarioTable:
    """The validated scenario table."""
    return ScenarioTable.model_validate(yaml.safe_load(path.read_text()))


def list_scenarios() -> tuple[Scenario, ...]:
    return load_table().scenarios


def get_scenario(scenario_id: str) -> Scenario:
    """The scenario `scenario_id`; UnknownScenario if there is none."""
    for s in load_table().scenarios:
        if s.id == scenario_id:
            return s
    known = ", ".join(s.id for s in load_table().scenarios)
    raise UnknownScenario(f"unknown scenario {scenario_id!r}; known: {known}")
